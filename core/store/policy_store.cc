#include "core/store/policy_store.h"

namespace lane {
namespace {

void create_tables(Db& db) {
  db.exec(
      "CREATE TABLE IF NOT EXISTS policies (policy_version INTEGER PRIMARY KEY, utime INTEGER NOT NULL,"
      " updates INTEGER NOT NULL, env_steps INTEGER NOT NULL, payload BLOB NOT NULL);"
      "CREATE TABLE IF NOT EXISTS best_policy (id INTEGER PRIMARY KEY CHECK (id = 1),"
      " policy_version INTEGER NOT NULL, success REAL NOT NULL, episodes INTEGER NOT NULL)");
}

}  // namespace

void save_policy(Db& db, const PolicyRow& r, int keep) {
  create_tables(db);
  Transaction tx(db);
  auto ins = db.prepare(
      "INSERT OR REPLACE INTO policies (policy_version, utime, updates, env_steps, payload) VALUES (?, ?, ?, ?, ?)");
  ins.bind(1, r.policy_version).bind(2, r.utime).bind(3, r.updates).bind(4, r.env_steps);
  ins.bind_blob(5, r.payload.data(), r.payload.size());
  ins.run();
  auto del = db.prepare(
      "DELETE FROM policies WHERE policy_version NOT IN "
      "(SELECT policy_version FROM policies ORDER BY policy_version DESC LIMIT ?)"
      " AND policy_version NOT IN (SELECT policy_version FROM best_policy)");
  del.bind(1, int64_t(keep < 1 ? 1 : keep));
  del.run();
  tx.commit();
}

std::optional<PolicyRow> load_policy(Db& db, int64_t version) {
  if (!db.has_table("policies")) return std::nullopt;
  const char* sql = version < 0
      ? "SELECT policy_version, utime, updates, env_steps, payload FROM policies ORDER BY policy_version DESC LIMIT 1"
      : "SELECT policy_version, utime, updates, env_steps, payload FROM policies WHERE policy_version = ?";
  auto q = db.prepare(sql);
  if (version >= 0) q.bind(1, version);
  if (!q.step()) return std::nullopt;
  PolicyRow r;
  r.policy_version = q.col_int(0);
  r.utime = q.col_int(1);
  r.updates = q.col_int(2);
  r.env_steps = q.col_int(3);
  r.payload = q.col_blob(4);
  return r;
}

int64_t newest_policy_version(Db& db) {
  if (!db.has_table("policies")) return -1;
  auto q = db.prepare("SELECT COALESCE(MAX(policy_version), -1) FROM policies");
  return q.step() ? q.col_int(0) : -1;
}

bool mark_best_policy(Db& db, const BestPolicy& b) {
  create_tables(db);
  Transaction tx(db);
  auto has = db.prepare("SELECT 1 FROM policies WHERE policy_version = ?");
  has.bind(1, b.policy_version);
  if (!has.step()) return false;
  auto put = db.prepare(
      "INSERT OR REPLACE INTO best_policy (id, policy_version, success, episodes) VALUES (1, ?, ?, ?)");
  put.bind(1, b.policy_version).bind(2, b.success).bind(3, b.episodes);
  put.run();
  tx.commit();
  return true;
}

std::optional<BestPolicy> load_best_policy(Db& db) {
  if (!db.has_table("best_policy")) return std::nullopt;
  auto q = db.prepare("SELECT policy_version, success, episodes FROM best_policy WHERE id = 1");
  if (!q.step()) return std::nullopt;
  return BestPolicy{q.col_int(0), q.col_double(1), q.col_int(2)};
}

}  // namespace lane
