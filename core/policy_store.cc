#include "core/policy_store.h"

namespace lane {

void save_policy(Db& db, const PolicyRow& r, int keep) {
  db.exec(
      "CREATE TABLE IF NOT EXISTS policies (policy_version INTEGER PRIMARY KEY, utime INTEGER NOT NULL,"
      " updates INTEGER NOT NULL, env_steps INTEGER NOT NULL, payload BLOB NOT NULL)");
  Transaction tx(db);
  auto ins = db.prepare(
      "INSERT OR REPLACE INTO policies (policy_version, utime, updates, env_steps, payload) VALUES (?, ?, ?, ?, ?)");
  ins.bind(1, r.policy_version).bind(2, r.utime).bind(3, r.updates).bind(4, r.env_steps);
  ins.bind_blob(5, r.payload.data(), r.payload.size());
  ins.run();
  auto del = db.prepare(
      "DELETE FROM policies WHERE policy_version NOT IN "
      "(SELECT policy_version FROM policies ORDER BY policy_version DESC LIMIT ?)");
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

}  // namespace lane
