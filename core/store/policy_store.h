// The `policies` table of a run database: the learner stores every policy payload it publishes
// (encode_policy bytes), so a trained policy can be run again later (`lane-env --policy
// learned`, `lane watch`) without the learner's full training state or its config. Rows are
// keyed by policy version; the learner keeps the newest `keep`, and the version marked best.
// The `best_policy` row (written by lane-monitor from evaluation episodes) names the version with
// the best evaluation success. Functions only; thread-safety is the Db's (one thread).
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "core/store/sqlite.h"

namespace lane {

struct PolicyRow {
  int64_t policy_version = 0, utime = 0, updates = 0, env_steps = 0;
  std::vector<uint8_t> payload;  // encode_policy() bytes (Policy::from_bytes reads them)
};

struct BestPolicy {
  int64_t policy_version = -1;
  double success = 0;  // mean success of its evaluation episodes
  int64_t episodes = 0;
};

// Inserts (or replaces the same version) and prunes to the newest `keep` plus the best-marked
// version, in one transaction; creates the tables when missing. Throws StorageError.
void save_policy(Db& db, const PolicyRow& row, int keep);

// The row of `version`, or the newest when version < 0; nullopt when there is none (or the
// database has no policies table: it is never created by a read). Throws StorageError.
std::optional<PolicyRow> load_policy(Db& db, int64_t version = -1);

// The newest stored version, -1 when none.
int64_t newest_policy_version(Db& db);

// Marks `best` as the run's best policy when its version is stored (then it is kept from
// pruning); returns false, changing nothing, when it is not. One transaction.
bool mark_best_policy(Db& db, const BestPolicy& best);
std::optional<BestPolicy> load_best_policy(Db& db);

}  // namespace lane
