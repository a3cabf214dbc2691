// The `policies` table of a run database: the learner stores the policy payload it publishes
// (encode_policy bytes) with every checkpoint, so a trained policy can be run again later
// (`lane-env --policy learned`, `lane watch`) without the learner's full training state or
// its config. Rows are keyed by policy version; the learner keeps the newest `keep`.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include "core/sqlite.h"

namespace lane {

struct PolicyRow {
  int64_t policy_version = 0, utime = 0, updates = 0, env_steps = 0;
  std::vector<uint8_t> payload;  // encode_policy() bytes (Policy::from_bytes reads them)
};

// Inserts (or replaces the same version) and prunes to the newest `keep`, in one transaction;
// creates the table when missing. Throws StorageError.
void save_policy(Db& db, const PolicyRow& row, int keep);

// The row of `version`, or the newest when version < 0; nullopt when there is none (or the
// database has no policies table: it is never created by a read). Throws StorageError.
std::optional<PolicyRow> load_policy(Db& db, int64_t version = -1);

}  // namespace lane
