// The embedder service loop over LCM: LANE_TRANSITION in (the same stream the replay reads), the
// replay's scan mode at start (cache fill after a restart), training in time slices between
// message handling, LANE_BONUS (chunked) and LANE_EMBEDDER status out, SQLite checkpoints.
// Borrows the Node; owns the Embedder. Handlers only queue; records are processed (and bad ones
// rejected with a log line, nothing published) outside LCM's callback. One thread.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "core/bus/heartbeat.h"
#include "core/bus/node.h"
#include "core/bus/policy_transfer.h"
#include "embedder/checkpoint.h"
#include "embedder/embedder.h"
#include "embedder/embedder_config.h"

namespace lane::embedder {

// The embedder's serving model, optimizer and counters as a checkpoint (service and `fit`).
Checkpoint make_checkpoint(Embedder& e);

struct ServiceStats {
  uint64_t records = 0, rejected = 0, duplicates = 0, bonus_messages = 0, status_messages = 0, rounds = 0;
  uint64_t rescans = 0, rescan_stale = 0, rescan_fetched = 0;  // rescan(): tuples found stale, tuples fetched
  uint64_t early_serves = 0;  // held models served before their serve point (hold_timeout_s)
};

class EmbedderService {
 public:
  // Throws FeatureError / ConfigError (bad features, a checkpoint of other sizes), StorageError.
  EmbedderService(Node& node, const EmbedderConfig& cfg);
  // Subscribes, restores the newest checkpoint, loads demo_db, scans the replay (when enabled)
  // and, with a trained model, relabels everything once.
  void start(bool scan_replay);
  // One iteration: handle messages up to timeout_ms, ingest, bonus new records, train a slice,
  // relabel + publish + checkpoint when a round ends, rescan when due.
  void step(int timeout_ms);
  // Asks the replay (keys only) for every tuple whose bonus is missing or from an older model than
  // the serving one: a transition this service never received, or a LANE_BONUS the replay never
  // did. Fetches the tuples it lacks (at most scan_page per call) and publishes their bonuses.
  // Returns the stale tuples found, -1 when the replay did not answer.
  int64_t rescan();
  void run();  // until stop_requested()

  Embedder& embedder() { return *emb_; }
  const ServiceStats& stats() const { return stats_; }

 private:
  void ingest_pending();
  // Fills the cache from the replay's scan mode, asking until every page came (start()).
  void scan_replay_store();
  void publish_bonuses(const std::vector<BonusEntry>& b);
  void publish_status();
  void save_checkpoint();
  // A held model waits for env steps that stopped coming (hold_timeout_s): serve it.
  void release_stalled_hold();
  // publish_planner: the serving model + goal latent (embedder/e2c.h) when there is a trained
  // model and demos; `force` sends it now, else only when planner_republish_s has passed.
  void publish_planner(bool force);
  Node& node_;
  Heartbeat heartbeat_;
  EmbedderConfig cfg_;
  std::unique_ptr<Embedder> emb_;
  std::unique_ptr<CheckpointStore> store_;
  std::vector<transition_t> pending_;
  ServiceStats stats_;
  double next_rescan_s_ = 0;
  std::unique_ptr<PolicyPublisher> planner_pub_;
  double next_planner_s_ = 0;
  std::vector<uint8_t> planner_bytes_;  // the serving model's LNE2 payload, encoded once per round
  int64_t last_env_steps_ = -1;
  double last_step_s_ = 0;  // when the env-step count last changed (release_stalled_hold)
  double next_status_s_ = 0;  // the status is re-sent every 5 s (E2C actors pace to its rounds)
};

}  // namespace lane::embedder
