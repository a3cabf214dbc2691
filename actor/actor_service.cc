#include "actor/actor_service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>

#include "actor/actor_claim.h"
#include "actor/episode_seeds.h"
#include "actor/demo_recorder.h"
#include "actor/frame_writer.h"
#include "actor/learned_policy.h"
#include "actor/planner_config.h"
#include "core/bus/channels.h"
#include "core/clock.h"
#include "core/bus/control.h"
#include "core/signals.h"
#include "lane/embedder_status_t.hpp"
#include "lane/episode_t.hpp"

namespace lane {

void register_actor_config(Config& cfg, ActorConfig* c) {
  cfg.add("actor.count", &c->count, 1, 64, "actors in the run");
  cfg.add("actor.eval_every", &c->eval_every, 0, 10000000, "env steps between evaluation rounds (0 = off)");
  cfg.add("actor.eval_episodes", &c->eval_episodes, 1, 1000, "episodes per evaluation round");
  cfg.add("actor.max_steps", &c->max_steps, 0, int64_t(1) << 40, "stop after this many training steps (0 = never)");
  cfg.add("actor.outbox_capacity", &c->outbox_capacity, 16, 1000000, "un-acked records kept before acting pauses");
  cfg.add("actor.resend_timeout_s", &c->resend_timeout_s, 0.01, 60.0, "resend a record not acked this long");
  cfg.add("actor.sync_with_learner", &c->sync_with_learner, "pace env steps to the learner's updates");
  cfg.add("actor.max_lead_steps", &c->max_lead_steps, 1, int64_t(1) << 40, "steps an actor may run ahead of the learner");
  cfg.add("actor.seed_steps", &c->seed_steps, 0, int64_t(1) << 40,
          "MoDem seeding: the run's first env steps act with the (BC) policy's mean + Gaussian noise (0 = off)");
  cfg.add("actor.seed_noise", &c->seed_noise, 0.0, 10.0, "std of the seeding-phase action noise (MoDem 0.05)");
  cfg.add("actor.seed_uniform", &c->seed_uniform,
          "TD-MPC seeding: the seeding steps act uniformly at random in [-1, 1], not with a policy");
  register_planner_config(cfg, &c->planner, &c->plan, &c->plan_schedule, /*owner=*/true);
  cfg.add("actor.video_dir", &c->video_dir, "directory for evaluation videos (empty = none)");
  cfg.add("actor.eval_video_every", &c->eval_video_every, 0, int64_t(1) << 40,
          "env steps between evaluation videos (the first evaluation round has one; 0 = none)");
  cfg.set_borrowing(true);
  cfg.add("run.seed", &c->seed, 0, int64_t(1) << 40, "seed of the run");
  cfg.add("run.steps", &c->run_steps, 0, int64_t(1) << 40, "env-step budget of the run (0 = none)");
  cfg.add("learner.utd", &c->utd, 0.0, 1000.0, "learner updates per env step (0: unlimited, no pacing)");
  cfg.add("learner.learning_starts", &c->warmup_steps, 0, int64_t(1) << 40, "env steps before the first update");
  cfg.add("learner.seed_updates", &c->seed_updates, 0, int64_t(1) << 62,
          "MoDem phase 2: updates in one block after seeding; the actors plan only with the model it produces");
  cfg.add("embedder.embed_every", &c->embed_every, 1, 100000000, "env steps between training rounds");
  cfg.add("embedder.serve_lag", &c->serve_lag, -1.0, 1.0,
          "each round's model serves this fraction of embed_every env steps after the round starts; the actors "
          "wait for a late one (-1: unpaced)");
  cfg.add("embedder.onnx_model", &c->onnx_model, "onnx features: the one file an E2C planner's features may name");
  cfg.set_borrowing(false);
}

double actor_step_limit(const ActorConfig& c, int64_t learner_updates, int64_t embedder_pace) {
  double limit = std::numeric_limits<double>::infinity();
  if (c.sync_with_learner && c.utd > 0)
    limit = (double(c.warmup_steps) + double(learner_updates) / c.utd) / c.count + double(c.max_lead_steps);
  if (c.serve_lag >= 0) limit = std::min(limit, double(embedder_pace) / c.count);
  return limit;
}

int64_t actor_step_share(int64_t run_steps, int count, int id) {
  if (run_steps <= 0 || count <= 0) return 0;
  return run_steps / count + (id < run_steps % count ? 1 : 0);
}

ActorService::ActorService(Node& node, std::unique_ptr<Env> env, const ActorConfig& cfg)
    : node_(node),
      env_(std::move(env)),
      cfg_(cfg),
      outbox_(OutboxOptions{cfg.id, cfg.epoch, static_cast<size_t>(cfg.outbox_capacity), cfg.resend_timeout_s}),
      heartbeat_(node, "actor"),
      policies_(node),
      share_(actor_step_share(cfg.run_steps, cfg.count, cfg.id)),
      seed_share_(actor_step_share(cfg.seed_steps, cfg.count, cfg.id)),
      next_eval_at_(cfg.eval_every > 0 ? (cfg.start_steps / cfg.eval_every + 1) * cfg.eval_every : -1),
      episode_counter_(cfg.start_steps),  // episode seeds of a restarted actor differ from its first ones
      epoch_(cfg.epoch),
      start_s_(mono_s()),
      rng_(static_cast<uint32_t>(cfg.seed * 1000003 + cfg.id * 7919 + 17)) {
  if (cfg.epoch < 1) throw std::invalid_argument("actor epoch must be >= 1");
  cfg_.planner = planner_options(cfg.planner, cfg.plan);
  MppiPlanner check(7, cfg_.planner);  // std::invalid_argument on inconsistent planner.* settings
  node_.subscribe<ack_t>(channel::kAck, [this](const ack_t& a) { on_ack(a); }, channel::kSmallQueue);
  node_.subscribe<heartbeat_t>(channel::kHeartbeat, [this](const heartbeat_t& h) { on_heartbeat(h); },
                               channel::kSmallQueue);
  node_.subscribe<control_t>(channel::kControl, [this](const control_t& c) { on_control(c); }, channel::kSmallQueue);
  node_.subscribe<stats_t>(channel::kStats, [this](const stats_t& s) { on_learner_stats(s); }, channel::kSmallQueue);
  if (cfg.serve_lag >= 0)
    node_.subscribe<embedder_status_t>(channel::kEmbedder, [this](const embedder_status_t& s) {
      // The pace only grows; a value no run reaches (past 2^40 steps) is ignored, and so is a
      // negative one (an unpaced embedder).
      constexpr int64_t kMaxPace = int64_t(1) << 40;
      if (s.pace_steps >= 0 && s.pace_steps <= kMaxPace) embedder_pace_ = std::max(embedder_pace_, s.pace_steps);
    }, channel::kSmallQueue);
  // The first round's serve point, as the embedder computes it (embedder_config.cc).
  if (cfg.serve_lag >= 0) embedder_pace_ = cfg.embed_every + std::llround(cfg.serve_lag * double(cfg.embed_every));
  n_.env_steps = cfg.start_steps;
  heartbeat_.set_state("running");
}

void ActorService::install_policy(int64_t version, const std::vector<uint8_t>& bytes) {
  try {
    std::string why;
    const char* kind = "policy";
    if (is_tdmpc_model(bytes)) {
      TdmpcPolicy m = TdmpcPolicy::from_bytes(bytes, cfg_.planner);
      why = policy_fits_env(m.spec().obs, *env_);
      if (why.empty()) model_.emplace(std::move(m)), policy_.reset(), e2c_.reset();
      kind = "TD-MPC model";
    } else if (embedder::is_e2c_model(bytes)) {
      embedder::E2cPolicy m = embedder::E2cPolicy::from_bytes(bytes, cfg_.planner, cfg_.onnx_model);
      why = e2c_fits_env(m, *env_);
      if (why.empty()) e2c_.emplace(std::move(m)), policy_.reset(), model_.reset();
      kind = "E2C planner";
    } else {
      Policy p = Policy::from_bytes(bytes);
      why = policy_fits_env(p.spec(), *env_);
      if (why.empty()) policy_.emplace(std::move(p)), model_.reset(), e2c_.reset();
    }
    if (!why.empty()) {
      ++n_.policies_refused;
      spdlog::warn("refused policy v{}: {}; keeping v{}", version, why, policy_version_);
      return;
    }
    policy_version_ = version;
    ++n_.policies_accepted;
    spdlog::info("{} v{} accepted ({} bytes)", kind, version, bytes.size());
  } catch (const std::exception& ex) {
    ++n_.policies_refused;
    spdlog::warn("refused policy v{}: {}; keeping v{}", version, ex.what(), policy_version_);
  }
}

void ActorService::on_ack(const ack_t& a) {
  const int64_t newest = newest_epoch_in_ack(a, cfg_.id);
  if (newest > epoch_)  // another process claimed this id while this one was not heard (stopped, cut off)
    throw std::runtime_error("actor id " + std::to_string(cfg_.id) + " was taken over by a newer process (epoch " +
                             std::to_string(newest) + " > " + std::to_string(epoch_) +
                             "); the replay no longer takes this one's records: stopping");
  outbox_.on_ack(a);
}

void ActorService::on_heartbeat(const heartbeat_t& h) {
  if (h.header.sender != node_.sender() || node_.handled_epoch() == node_.epoch()) return;
  if (should_yield_id(h, mono_s() - start_s_))
    throw ActorIdInUse("actor id " + std::to_string(cfg_.id) + " is in use: another " + node_.sender() + " (pid " +
                       std::to_string(h.pid) + ", up " + std::to_string(int(h.uptime_s)) +
                       " s) sends heartbeats; this newer one stops");
}

void ActorService::on_control(const control_t& c) {
  if (!control_targets(c, "actor", node_.sender())) return;
  if (c.command == "evaluate") eval_requested_ = true;
  else if (c.command == "pause") paused_ = true;
  else if (c.command == "resume") paused_ = false;
  else if (c.command == "shutdown") shutdown_ = true;
}

void ActorService::on_learner_stats(const stats_t& s) {
  if (s.role != "learner") return;
  int64_t updates = -1, pace = -1, plan_from = -1;
  for (int i = 0; i < s.n && i < int(s.names.size()) && i < int(s.values.size()); ++i) {
    if (s.names[i] == "updates") stat_count(s.values[i], &updates);
    if (s.names[i] == "pace_updates") stat_count(s.values[i], &pace);
    if (s.names[i] == "plan_from_version") stat_count(s.values[i], &plan_from);
  }
  if (cfg_.seed_updates > 0) {  // a learner with a phase-2 block paces by its pace_updates
    if (pace >= 0) learner_updates_ = pace, learner_seen_ = true;
    plan_from_version_ = std::max(plan_from_version_, plan_from);
  } else if (updates >= 0) {
    learner_updates_ = updates, learner_seen_ = true;
  }
}

void ActorService::send_due() {
  for (const transition_t* r : outbox_.due(mono_s())) {
    transition_t copy = *r;
    node_.publish(channel::kTransition, copy);
  }
}

void ActorService::publish_stats() {
  double now = mono_s();
  if (now - last_stats_s_ < 1.0) return;
  last_stats_s_ = now;
  lane::publish_stats(node_, "actor",
                {{"env_steps", double(n_.env_steps)},
                 {"episodes", double(n_.episodes)},
                 {"eval_episodes", double(n_.eval_episodes)},
                 {"policy_version", double(policy_version_)},
                 {"policies_refused", double(n_.policies_refused)},
                 {"outbox_pending", double(outbox_.pending())},
                 {"resends", double(outbox_.resends())},
                 {"bad_acks", double(outbox_.bad_acks())},
                 {"clamped_actions", double(env_->stats().clamped_actions)},
                 {"plan_ms", n_.planned_steps > 0 ? 1e3 * n_.plan_s / double(n_.planned_steps) : 0.0},
                 {"throttled_s", n_.throttled_s_x1000 / 1000.0}});
  heartbeat_.set_detail("steps " + std::to_string(n_.env_steps) + " policy v" + std::to_string(policy_version_) +
                        " outbox " + std::to_string(outbox_.pending()));
}

void ActorService::pump(int timeout_ms) {
  node_.spin_once(timeout_ms);
  if (auto p = policies_.take()) install_policy(p->first, p->second);
  send_due();
  heartbeat_.tick();
  publish_stats();
}

void ActorService::wait_for_learner() {
  // Update-to-data control: this actor's share of the run's steps may lead the learner's
  // updates / utd by at most max_lead_steps (the learner waits for data the same way).
  double t0 = mono_s();
  while (!stop_requested() && !shutdown_) {
    bool full = outbox_.full();
    const bool ahead = double(n_.env_steps) >= actor_step_limit(cfg_, learner_updates_, embedder_pace_);
    // MoDem's seeding is acted by the (BC) policy only: no training step before one arrives
    // (TD-MPC's, uniformly at random, needs none).
    const bool no_policy = cfg_.seed_steps > 0 && !cfg_.seed_uniform && !has_policy();
    // After seeding with a phase-2 block: no planned step before the model the block produced.
    const bool await_block = cfg_.seed_updates > 0 && cfg_.seed_steps > 0 && n_.env_steps >= seed_share_ &&
                             (plan_from_version_ < 0 || policy_version_ < plan_from_version_);
    if (!full && !ahead && !paused_ && !no_policy && !await_block) break;
    pump(20);
  }
  n_.throttled_s_x1000 += static_cast<int64_t>((mono_s() - t0) * 1000);
}

void ActorService::publish_record(int32_t step, const Observation& obs, const Action* a, const StepResult* r) {
  RecordMeta m;
  m.actor_id = cfg_.id;
  m.actor_epoch = epoch_;
  m.episode_id = episode_id_;
  m.policy_version = static_cast<int32_t>(policy_version_);
  m.is_demo = false;
  m.sender = node_.sender();
  outbox_.add(make_record(m, env_->task(), step, 0, obs, a, r));  // Outbox stamps the seq
  send_due();
}

Action ActorService::choose_action(const Observation& obs, bool eval, bool first_step) {
  Action a{};
  // TD-MPC evaluates its schedules once per episode, at the run step the episode starts.
  if (first_step) episode_plan_ = scheduled_plan(cfg_.plan, cfg_.plan_schedule, run_steps_seen());
  const bool seeding = !eval && n_.env_steps < seed_share_;
  if ((seeding && cfg_.seed_uniform) || !has_policy()) {  // TD-MPC's seeding, or nothing held yet
    std::uniform_real_distribution<float> u(-1.f, 1.f);
    for (float& x : a) x = u(rng_);
  } else if (model_) {
    const float* proprio = model_->spec().obs.proprio_dim > 0 ? obs.proprio.data() : nullptr;
    if (seeding) {  // MoDem phase 2: pi(z) + noise, no planning
      model_->act_policy(obs.images.data(), proprio, float(cfg_.seed_noise), rng_, a.data());
    } else {
      const double t0 = mono_s();
      PlanOptions o = episode_plan_;
      o.explore = !eval;
      model_->act(obs.images.data(), proprio, o, first_step, rng_, a.data());
      n_.plan_s += mono_s() - t0;
      ++n_.planned_steps;
    }
  } else if (e2c_) {  // E2C: MPC toward the demos' goal latent from the first step (no seeding phase)
    const double t0 = mono_s();
    PlanOptions o = episode_plan_;
    o.explore = !eval;
    e2c_->act(observation_view(obs), o, first_step, rng_, a.data());
    n_.plan_s += mono_s() - t0;
    ++n_.planned_steps;
  } else {
    const float* proprio = policy_->spec().proprio_dim > 0 ? obs.proprio.data() : nullptr;
    policy_->act(obs.images.data(), proprio, eval || seeding, rng_, a.data());
    if (seeding) {  // MoDem: BC policy + Gaussian noise
      std::normal_distribution<float> noise(0.f, static_cast<float>(cfg_.seed_noise));
      for (float& x : a) x = std::clamp(x + noise(rng_), -1.f, 1.f);
    }
  }
  return a;
}

void ActorService::run_episode(bool eval, FrameWriter* video) {
  int64_t k = episode_counter_++;
  const uint64_t seed = actor_episode_seed(cfg_.seed, cfg_.id, k, eval);
  // Unique per actor id (runs before epochs were counters used the wall clock in us, consecutive
  // too).
  episode_id_ = actor_episode_id(epoch_, k);
  Observation obs = env_->reset(seed);
  if (video) video->write(obs, "");
  if (!eval) {
    wait_for_learner();
    publish_record(0, obs, nullptr, nullptr);
  }
  float ret = 0;
  int len = 0;
  bool success = false;
  int64_t version = policy_version_;
  for (;;) {
    if (!eval) wait_for_learner();
    if (stop_requested() || shutdown_) return;
    if (!eval && at_share()) return;  // the budget ends mid-episode: no LANE_EPISODE for the cut one
    Action a = choose_action(obs, eval, len == 0);
    StepResult r = env_->step(a);
    ++len;
    ret += r.reward;
    success = success || r.success;
    if (!eval) {
      ++n_.env_steps;
      publish_record(len, r.obs, &a, &r);
    }
    pump(0);
    obs = std::move(r.obs);
    if (video) video->write(obs, "");
    if (r.terminal || r.truncated) break;
  }
  episode_t e;
  e.actor_id = cfg_.id;
  e.episode_id = episode_id_;
  e.task = env_->task();
  e.episode_return = ret;
  e.length = len;
  e.success = success;
  e.eval = eval;
  e.policy_version = version;
  e.env_steps = n_.env_steps;
  node_.publish(channel::kEpisode, e);
  if (eval) ++n_.eval_episodes;
  else ++n_.episodes;
}

// A writer for this round's first evaluation episode when a video is due
// (runs/<name>/videos/eval_actor<id>_step<env steps>.mp4), else none. A failure to write one is
// logged; the evaluation goes on without it.
std::unique_ptr<FrameWriter> ActorService::eval_video() {
  if (cfg_.video_dir.empty() || cfg_.eval_video_every <= 0 || n_.env_steps < next_video_at_ ||
      !env_->config().render)
    return nullptr;
  next_video_at_ = n_.env_steps + cfg_.eval_video_every;
  const std::string path = cfg_.video_dir + "/eval_actor" + std::to_string(cfg_.id) + "_step" +
                           std::to_string(n_.env_steps) + ".mp4";
  try {
    std::filesystem::create_directories(cfg_.video_dir);
    return std::make_unique<FrameWriter>("", path, env_->config().policy_hz, 2);
  } catch (const std::exception& e) {
    spdlog::warn("no evaluation video {}: {}", path, e.what());
    return nullptr;
  }
}

bool ActorService::drain(double timeout_s) {
  double t0 = mono_s();
  while (!outbox_.empty() && mono_s() - t0 < timeout_s) pump(10);
  return outbox_.empty();
}

int ActorService::run() {
  spdlog::info("actor {} on task {} (epoch {}, from step {}, share {})", cfg_.id, env_->task(), epoch_,
               n_.env_steps, share_);
  bool held = false;
  while (!stop_requested() && !shutdown_) {
    if (cfg_.max_steps > 0 && n_.env_steps >= cfg_.max_steps) break;
    bool scheduled = next_eval_at_ > 0 && n_.env_steps >= next_eval_at_;
    if ((scheduled || eval_requested_) && has_policy()) {
      eval_requested_ = false;
      if (scheduled) next_eval_at_ += cfg_.eval_every;
      heartbeat_.set_state("evaluating");
      std::unique_ptr<FrameWriter> video = eval_video();
      for (int i = 0; i < cfg_.eval_episodes && !stop_requested() && !shutdown_; ++i)
        run_episode(true, i == 0 ? video.get() : nullptr);
      heartbeat_.set_state(held ? "done" : "running");
      heartbeat_.tick(true);  // lane-monitor asks a holding actor for more rounds when it shows "done"
      continue;
    }
    if (at_share()) {  // the run's budget: hold, keep acking and evaluating until shutdown
      if (!held) {
        held = true;
        spdlog::info("took its share of the run's budget ({} steps); holding", share_);
        heartbeat_.set_state("done");
        heartbeat_.tick(true);
      }
      pump(50);
      continue;
    }
    run_episode(false);
  }
  if (n_.planned_steps > 0)
    spdlog::info("planned {} actions ({}), {:.1f} ms each", n_.planned_steps, e2c_ ? "E2C planner" : "TD-MPC models",
                 1e3 * n_.plan_s / double(n_.planned_steps));
  // Give the replay a moment to ack what is still in the outbox.
  heartbeat_.set_state("stopping");
  if (!drain(3.0)) spdlog::warn("stopping with {} un-acked records", outbox_.pending());
  heartbeat_.tick(true);
  return 0;
}

}  // namespace lane
