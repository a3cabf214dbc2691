// The run's observer (used by scripts/lane): listens to heartbeats, episodes, stats and embedder
// status; records episodes and embedder status into the run database (`episodes`, `metrics`);
// renders the one-line progress and the status table; decides when the env-step budget is spent.
// Owns its tables; borrows the Node. Not thread-safe.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "core/node.h"
#include "core/sqlite.h"
#include "lane/embedder_status_t.hpp"
#include "lane/episode_t.hpp"
#include "lane/heartbeat_t.hpp"
#include "lane/stats_t.hpp"

namespace lane {

class RunMonitor {
 public:
  // db_path empty: observe only.
  RunMonitor(Node& node, const std::string& db_path, int eval_window = 10);

  int64_t env_steps() const;            // sum over actors of their latest reported env steps
  double updates_per_s() const;         // the learner's latest figure
  int64_t learner_updates() const;
  // Mean success of the latest eval_window evaluation episodes; -1 when none yet.
  double eval_success() const;
  int eval_episodes() const { return eval_count_; }
  int64_t policy_version() const { return policy_version_; }
  double epsilon() const { return epsilon_; }
  int live_roles(const std::string& role, double within_s) const;

  std::string progress_line(int64_t budget) const;
  std::string status_table() const;

  void on_episode(const episode_t& e);
  void on_stats(const stats_t& s);
  void on_heartbeat(const heartbeat_t& h);
  void on_embedder(const embedder_status_t& e);

 private:
  struct Beat {
    heartbeat_t hb;
    double seen_s;
  };
  Node& node_;
  std::unique_ptr<Db> db_;
  int eval_window_;
  std::map<std::string, Beat> beats_;
  std::map<std::string, int64_t> actor_steps_;
  std::vector<bool> eval_recent_;
  int eval_count_ = 0;
  int64_t policy_version_ = -1;
  double epsilon_ = -1;
  double updates_per_s_ = 0;
  int64_t updates_ = 0;
};

}  // namespace lane
