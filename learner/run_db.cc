#include "learner/run_db.h"

namespace lane::learner {

RunDb::RunDb(Db& db) : db_(db) {
  db_.exec(
      "CREATE TABLE IF NOT EXISTS learner_checkpoints (id INTEGER PRIMARY KEY AUTOINCREMENT, utime INTEGER NOT NULL,"
      " updates INTEGER NOT NULL, env_steps INTEGER NOT NULL, policy_version INTEGER NOT NULL, state BLOB NOT NULL);"
      "CREATE TABLE IF NOT EXISTS learner_metrics (utime INTEGER NOT NULL, updates INTEGER NOT NULL,"
      " name TEXT NOT NULL, value REAL);"
      "CREATE INDEX IF NOT EXISTS learner_metrics_name ON learner_metrics(name, utime);");
}

void RunDb::save_checkpoint(const CheckpointRow& r, int keep) {
  Transaction tx(db_);
  auto ins = db_.prepare(
      "INSERT INTO learner_checkpoints (utime, updates, env_steps, policy_version, state) VALUES (?, ?, ?, ?, ?)");
  ins.bind(1, r.utime).bind(2, r.updates).bind(3, r.env_steps).bind(4, r.policy_version);
  ins.bind_blob(5, r.state.data(), r.state.size());
  ins.run();
  auto del = db_.prepare(
      "DELETE FROM learner_checkpoints WHERE id NOT IN (SELECT id FROM learner_checkpoints ORDER BY id DESC LIMIT ?)");
  del.bind(1, int64_t(keep < 1 ? 1 : keep));
  del.run();
  tx.commit();
}

std::optional<CheckpointRow> RunDb::latest_checkpoint() {
  auto q = db_.prepare(
      "SELECT id, utime, updates, env_steps, policy_version, state FROM learner_checkpoints ORDER BY id DESC LIMIT 1");
  if (!q.step()) return std::nullopt;
  CheckpointRow r;
  r.id = q.col_int(0);
  r.utime = q.col_int(1);
  r.updates = q.col_int(2);
  r.env_steps = q.col_int(3);
  r.policy_version = q.col_int(4);
  r.state = q.col_blob(5);
  return r;
}

int64_t RunDb::checkpoint_count() {
  auto q = db_.prepare("SELECT COUNT(*) FROM learner_checkpoints");
  q.step();
  return q.col_int(0);
}

void RunDb::write_metrics(int64_t utime, int64_t updates, const std::vector<std::pair<std::string, double>>& values) {
  Transaction tx(db_);
  auto ins = db_.prepare("INSERT INTO learner_metrics (utime, updates, name, value) VALUES (?, ?, ?, ?)");
  for (auto& [name, v] : values) {
    ins.bind(1, utime).bind(2, updates).bind(3, name).bind(4, v);
    ins.run();
  }
  tx.commit();
}

}  // namespace lane::learner
