// lane-learner's service loop: pulls batches from the replay through BatchClient, gates updates
// by the update-to-data ratio (env steps from the replay's LANE_STATS: online_tuples +
// evicted_tuples), runs SAC (optionally MoDem BC first), sends PER priorities, publishes the actor
// on LANE_POLICY, checkpoints and logs metrics to the run DB, and reports on LANE_STATS /
// LANE_HEARTBEAT. Borrows Node and Db; owns the agent. Single-threaded (the Node's thread).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

#include "core/batch_client.h"
#include "core/heartbeat.h"
#include "core/mac.h"
#include "core/node.h"
#include "core/policy_transfer.h"
#include "core/sqlite.h"
#include "learner/run_db.h"
#include "learner/sac_agent.h"
#include "learner/utd.h"
#include "lane/control_t.hpp"
#include "lane/stats_t.hpp"

namespace lane::learner {

struct LearnerOptions {
  double utd = 1.0;                // updates per env step (0: unlimited)
  int64_t learning_starts = 0;     // env steps before SAC updates start
  int publish_every = 100;         // updates between LANE_POLICY versions
  int checkpoint_every = 1000;     // updates between checkpoints
  int keep_checkpoints = 3;
  int keep_policies = 10;          // published policies kept in the run DB (besides the best)
  float demo_fraction = -1;        // requested p_d; < 0: the replay's configured / annealed one
  bool prioritized = false;        // PER batches + |TD| priorities back to the replay
  int bc_steps = 0;                // MoDem BC pretraining updates on demo-only batches (0: off)
  double stats_period_s = 1.0;     // LANE_STATS + metrics rows
  int prefetch = 2;
};

class LearnerService {
 public:
  // Resumes from the newest checkpoint in db when there is one.
  LearnerService(Node& node, Db& db, const SacConfig& sac, const LearnerOptions& o);

  // Runs until stop_requested(), a shutdown command or divergence. Returns the exit code:
  // 0 after a final checkpoint, 1 when updates diverged (last good checkpoint kept).
  int run();
  // One loop iteration (spin up to timeout_ms, at most one update). For tests. Returns false
  // once the service stopped (diverged or shut down).
  bool iterate(int timeout_ms);
  void checkpoint();
  void publish_policy();

  const SacAgent& agent() const { return *agent_; }
  int64_t env_steps() const { return env_steps_; }
  int64_t policy_version() const { return policy_version_; }
  bool diverged() const { return diverged_; }
  bool resumed() const { return resumed_; }
  uint64_t bad_batches() const { return bad_batches_; }
  uint64_t demo_short_batches() const { return demo_short_; }
  BatchClient& batch_client() { return *client_; }
  std::vector<std::pair<std::string, double>> stats_snapshot(double now_s);

 private:
  void on_stats(const stats_t& s);
  void on_control(const control_t& c);
  bool bc_phase(int timeout_ms);
  void report(double now_s, bool force);

  Node& node_;
  RunDb db_;
  SacConfig sac_;
  LearnerOptions o_;
  std::unique_ptr<SacAgent> agent_;
  std::unique_ptr<BatchClient> client_;
  PolicyPublisher publisher_;
  Heartbeat heartbeat_;
  UtdGate gate_;
  TrainBatch tb_;

  int64_t env_steps_ = 0, policy_version_ = -1;
  std::vector<uint8_t> published_;  // payload of policy_version_, stored with each checkpoint
  bool resumed_ = false, diverged_ = false, paused_ = false, shutdown_ = false, checkpoint_req_ = false;
  uint64_t bad_batches_ = 0, demo_short_ = 0;
  // Metrics accumulated since the last report.
  struct Window {
    int n = 0, actor_n = 0;
    double critic = 0, actor = 0, alpha = 0, q1 = 0, q2 = 0, target = 0, clipped = 0, entropy = 0;
    double demo_frac = 0, bonus = 0, update_s = 0, wait_s = 0, bc_loss = 0;
    int bc_n = 0;
  } w_;
  double last_report_s_ = 0;
  double wait_start_s_ = -1;
  std::string last_bad_reason_;
};

}  // namespace lane::learner
