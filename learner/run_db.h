// The learner's tables in the run database: learner_checkpoints (full training state blobs with
// counters; the newest row is what a restart resumes from; the oldest beyond `keep` are deleted)
// and learner_metrics (long format: utime, updates, name, value). Borrows the Db; one thread.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "core/store/policy_store.h"
#include "core/store/sqlite.h"

namespace lane::learner {

struct CheckpointRow {
  int64_t id = 0, utime = 0, updates = 0, env_steps = 0, policy_version = 0;
  std::vector<uint8_t> state;  // Trainer::save_state()
};

class RunDb {
 public:
  // Creates the tables when missing. Throws StorageError.
  explicit RunDb(Db& db);
  // Inserts a checkpoint and prunes to the newest `keep`, in one transaction.
  void save_checkpoint(const CheckpointRow& row, int keep);
  std::optional<CheckpointRow> latest_checkpoint();
  // Every published policy (core/store/policy_store.h): the newest `keep` and the best are kept.
  void save_policy(const PolicyRow& row, int keep) { lane::save_policy(db_, row, keep); }
  int64_t newest_policy_version() { return lane::newest_policy_version(db_); }
  std::optional<PolicyRow> newest_policy() { return lane::load_policy(db_, -1); }
  int64_t checkpoint_count();
  void write_metrics(int64_t utime, int64_t updates, const std::vector<std::pair<std::string, double>>& values);

 private:
  Db& db_;
};

}  // namespace lane::learner
