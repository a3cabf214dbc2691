// lane-actor's loop (DESIGN.md 1, 4): steps one task, acts with the newest accepted LANE_POLICY
// (random until the first one; a TD-MPC model is planned with, MoDem appendix B), publishes every training step as a LANE_TRANSITION through the
// Outbox (resent until LANE_ACK covers it; a full outbox pauses acting, never drops), one
// LANE_EPISODE per episode, and runs deterministic evaluation episodes every `eval_every` env
// steps or on a LANE_CONTROL "evaluate". Owns the env and the policy; borrows the Node.
// Single-threaded.
#pragma once

#include <memory>
#include <optional>
#include <random>
#include <string>

#include "actor/env.h"
#include "core/config.h"
#include "core/bus/heartbeat.h"
#include "core/bus/node.h"
#include "core/bus/outbox.h"
#include "core/policy/policy.h"
#include "core/bus/policy_transfer.h"
#include "core/policy/plan_schedule.h"
#include "core/policy/tdmpc_policy.h"
#include "embedder/e2c.h"
#include "lane/ack_t.hpp"
#include "lane/control_t.hpp"
#include "lane/heartbeat_t.hpp"
#include "lane/stats_t.hpp"

namespace lane {

class FrameWriter;

struct ActorConfig {
  int id = 0;
  int count = 1;                 // actors in the run (shares the learner's pace)
  int64_t seed = 0;              // run.seed
  int eval_every = 1000;         // env steps of this actor between evaluation rounds (0 = off)
  int eval_episodes = 5;         // episodes per evaluation round of this actor
  int64_t max_steps = 0;         // stop after this many training steps (0 = run until stopped)
  int64_t run_steps = 0;         // run.steps: the run's step budget (0 = none); this actor takes
                                 // its share (actor_step_share), then holds: no more training
                                 // steps, evaluations on request, until shutdown
  int64_t start_steps = 0;       // training steps this actor id already has in the run (stored
                                 // by the replay; scripts/lane passes them on every start)
  int outbox_capacity = 4096;
  double resend_timeout_s = 0.5;
  bool sync_with_learner = true; // pace the env to the learner's updates (update-to-data ratio)
  // Pace the env to the embedder's serve points (embedder.serve_lag >= 0): at most the pace its
  // status announces (LANE_EMBEDDER pace_steps; before one arrives, the first round's:
  // embed_every x (1 + serve_lag)), this actor's share of it.
  double serve_lag = -1;
  int64_t embed_every = 300;     // embedder.embed_every: run env steps between its rounds
  std::string onnx_model;        // embedder.onnx_model: the only ONNX file an E2C planner may open
  double utd = 1.0;              // learner updates per env step (learner.utd)
  int64_t warmup_steps = 0;      // learner.learning_starts: run steps before the first update
  int64_t max_lead_steps = 200;  // steps this actor may run ahead of the learner's pace
  int64_t seed_steps = 0;        // MoDem seeding: the run's first env steps (this actor takes its
                                 // actor_step_share) act with the policy's mean + noise, and no
                                 // training step is taken before a policy arrives
  int64_t seed_updates = 0;      // learner.seed_updates: MoDem's phase-2 block; > 0: after its seeding
                                 // share this actor plans only with the model the block produced
  double seed_noise = 0.3;       // std of that Gaussian noise (actions clamped to [-1, 1]; for a
                                 // TD-MPC model clipped to +-0.3 first, as TD-MPC's pi(z, std))
  bool seed_uniform = false;     // TD-MPC seeding instead: those steps act uniformly at random in
                                 // [-1, 1] whatever policy is held, and none waits for one
  MppiOptions planner;           // planner.*: MPPI at each step with a TD-MPC model
  PlanOptions plan;              // the horizon and std floor at the end of their schedules
  PlanSchedule plan_schedule;    // TD-MPC's schedules of both, over the run's env steps
  int64_t epoch = 1;             // record epoch of this process (claim_actor_id), >= 1
  std::string video_dir;         // evaluation videos go here ("" = none; lane train: runs/<name>/videos)
  int64_t eval_video_every = 5000;  // env steps of this actor between them (the first round has one)
};

// Registers actor.* (and the shared run.seed, run.steps, learner.utd) keys.
void register_actor_config(Config& cfg, ActorConfig* c);

// Actor `id`'s share of a run budget of `run_steps` env steps split over `count` actors: the
// shares differ by at most one and sum to run_steps (0 when run_steps is 0: no budget).
int64_t actor_step_share(int64_t run_steps, int count, int id);

// The env steps one actor may have taken before it waits: its share (1 / count) of the run's
// pace plus max_lead_steps. The learner paces (sync_with_learner, utd > 0) at learning_starts +
// updates / utd run steps; the embedder (serve_lag >= 0) at the pace it announces, with no
// lead: its next model serves at exactly that step; with both, the lower limit holds; with
// neither, +infinity.
double actor_step_limit(const ActorConfig& c, int64_t learner_updates, int64_t embedder_pace);

struct ActorCounters {
  int64_t env_steps = 0;         // training steps taken (published)
  int64_t episodes = 0;
  int64_t eval_episodes = 0;
  int64_t policies_accepted = 0;
  int64_t policies_refused = 0;  // bad bytes or wrong shapes
  int64_t throttled_s_x1000 = 0; // time spent waiting for the learner, ms
  int64_t planned_steps = 0;     // actions planned (a TD-MPC model or the E2C planner)
  double plan_s = 0;             // time they took
};

class ActorService {
 public:
  ActorService(Node& node, std::unique_ptr<Env> env, const ActorConfig& cfg);

  // Runs until stop_requested(), a "shutdown" control, or max_steps (holding once its share of
  // run_steps is taken). Returns 0.
  int run();
  // One episode (training or evaluation). Exposed for tests.
  // With `video`, every frame (front | wrist) goes into it.
  void run_episode(bool eval, FrameWriter* video = nullptr);
  // Keeps handling messages and resending for up to timeout_s or until every record is acked.
  // Returns true when the outbox is empty.
  bool drain(double timeout_s);

  // Handles messages (installing a newly received policy), sends due records, heartbeat, stats.
  void pump(int timeout_ms);

  const ActorCounters& counters() const { return n_; }
  int64_t policy_version() const { return policy_version_; }
  // The TD-MPC model planned with (null when there is none), and this episode's plan options.
  const TdmpcPolicy* model() const { return model_ ? &*model_ : nullptr; }
  const PlanOptions& episode_plan() const { return episode_plan_; }
  const Outbox& outbox() const { return outbox_; }

 private:
  std::unique_ptr<FrameWriter> eval_video();
  bool at_share() const { return share_ > 0 && n_.env_steps >= share_; }
  void wait_for_learner();
  void send_due();
  void publish_record(int32_t step, const Observation& obs, const Action* a, const StepResult* r);
  Action choose_action(const Observation& obs, bool eval, bool first_step);
  // The run's env steps as this actor knows them: its own training steps x actor.count (the
  // actors are paced alike), what TD-MPC's schedules are evaluated at.
  int64_t run_steps_seen() const { return n_.env_steps * cfg_.count; }
  bool has_policy() const { return policy_.has_value() || model_.has_value() || e2c_.has_value(); }
  void install_policy(int64_t version, const std::vector<uint8_t>& bytes);
  void on_ack(const ack_t& a);
  void on_heartbeat(const heartbeat_t& h);
  void on_control(const control_t& c);
  void on_learner_stats(const stats_t& s);
  void publish_stats();

  Node& node_;
  std::unique_ptr<Env> env_;
  ActorConfig cfg_;
  Outbox outbox_;
  Heartbeat heartbeat_;
  PolicyReceiver policies_;
  std::optional<Policy> policy_;       // a SAC policy, or
  std::optional<TdmpcPolicy> model_;   // a TD-MPC model (planned with), never both
  std::optional<embedder::E2cPolicy> e2c_;  // or the embedder's E2C planner (variant e2c)
  int64_t policy_version_ = -1;
  int64_t learner_updates_ = 0;  // its updates, or with a phase-2 block its pace_updates
  int64_t plan_from_version_ = -1;  // with a block: the first model version to plan with (learner's stats)
  int64_t embedder_pace_ = 0;    // run env steps the embedder allows (its status), see serve_lag
  bool learner_seen_ = false;
  bool eval_requested_ = false;
  bool paused_ = false;
  bool shutdown_ = false;
  int64_t share_;                       // training steps this actor id takes in the run (0 = no limit)
  int64_t seed_share_;                  // of them the first seeding steps
  int64_t next_eval_at_;
  int64_t next_video_at_ = 0;  // env steps: the next evaluation round from then records a video
  int64_t episode_counter_ = 0;
  PlanOptions episode_plan_;   // the schedules' values at this episode's first step (as TD-MPC)
  int64_t episode_id_ = 0;
  int64_t epoch_;
  double start_s_;
  std::mt19937 rng_;
  ActorCounters n_;
  double last_stats_s_ = 0;
};

}  // namespace lane
