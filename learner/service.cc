#include "learner/service.h"

#include <spdlog/spdlog.h>

#include <cmath>

#include "core/channels.h"
#include "core/clock.h"
#include "core/control.h"
#include "core/demo_count.h"
#include "core/heartbeat.h"
#include "core/signals.h"

namespace lane::learner {

LearnerService::LearnerService(Node& node, Db& db, const SacConfig& sac, const LearnerOptions& o)
    : node_(node),
      db_(db),
      sac_(sac),
      o_(o),
      agent_(std::make_unique<SacAgent>(sac)),
      publisher_(node),
      heartbeat_(node, "learner") {
  gate_.utd = o.utd;
  gate_.learning_starts = o.learning_starts;
  if (auto row = db_.latest_checkpoint()) {
    agent_->load_state(row->state);  // nn::FormatError: config does not match the checkpoint
    env_steps_ = row->env_steps;
    // Versions never repeat: a checkpoint older than the newest stored policy continues after it.
    policy_version_ = std::max(row->policy_version, db_.newest_policy_version());
    resumed_ = true;
    spdlog::info("resumed from checkpoint {} (updates {}, env steps {}, policy v{})", row->id, row->updates,
                 row->env_steps, row->policy_version);
  }
  BatchClientOptions bo;
  bo.client = node.sender();
  bo.batch_size = sac.batch_size;
  bo.prefetch = o.prefetch;
  bo.mode = o.prioritized ? batch_request_t::MODE_PRIORITIZED : batch_request_t::MODE_UNIFORM;
  bo.demo_fraction = agent_->bc_updates() < o.bc_steps ? 1.f : o.demo_fraction;
  client_ = std::make_unique<BatchClient>(node, bo);
  node.subscribe<stats_t>(channel::kStats, [this](const stats_t& s) { on_stats(s); }, channel::kSmallQueue);
  node.subscribe<control_t>(channel::kControl, [this](const control_t& c) { on_control(c); }, channel::kSmallQueue);
  last_report_s_ = mono_s();
  publish_policy();  // on start: actors get the current (initial, pretrained or resumed) policy
}

void LearnerService::on_stats(const stats_t& s) {
  if (s.role != "replay") return;
  int64_t online = -1, evicted = 0;
  for (int i = 0; i < s.n && i < int(s.names.size()) && i < int(s.values.size()); ++i) {
    if (s.names[size_t(i)] == "online_tuples" && !stat_count(s.values[size_t(i)], &online)) return;
    if (s.names[size_t(i)] == "evicted_tuples" && !stat_count(s.values[size_t(i)], &evicted)) return;
  }
  // Online steps stitched so far = held + evicted; never goes back (a restarted replay forgets
  // its eviction count).
  if (online >= 0) env_steps_ = std::max(env_steps_, online + evicted);
}

void LearnerService::on_control(const control_t& c) {
  if (!control_targets(c, "learner", node_.sender())) return;
  if (c.command == "pause") paused_ = true;
  if (c.command == "resume") paused_ = false;
  if (c.command == "checkpoint") checkpoint_req_ = true;
  if (c.command == "shutdown") shutdown_ = true;
}

void LearnerService::publish_policy() {
  ++policy_version_;
  published_ = agent_->policy_bytes();
  db_.save_policy({policy_version_, now_us(), agent_->updates(), env_steps_, published_}, o_.keep_policies);
  int chunks = publisher_.publish(policy_version_, published_);
  spdlog::debug("published policy v{} ({} chunks)", policy_version_, chunks);
}

void LearnerService::checkpoint() {
  if (diverged_) return;  // keep the last good one
  CheckpointRow r;
  r.utime = now_us();
  r.updates = agent_->updates();
  r.env_steps = env_steps_;
  r.policy_version = policy_version_;
  r.state = agent_->save_state();
  db_.save_checkpoint(r, o_.keep_checkpoints);
  spdlog::info("checkpoint at update {} ({} bytes)", r.updates, r.state.size());
}

bool LearnerService::bc_phase(int timeout_ms) {
  auto b = client_->try_take();
  if (!b) return true;
  std::string why;
  if (!from_batch(*b, sac_.spec, tb_, &why)) {
    ++bad_batches_;
    last_bad_reason_ = why;
    return true;
  }
  if (tb_.demos < tb_.size) {
    ++demo_short_;  // BC needs demo-only batches (requested demo fraction 1)
    if (tb_.demos == 0) return true;
  }
  float loss = agent_->bc_update(tb_);
  w_.bc_loss += loss;
  ++w_.bc_n;
  if (agent_->bc_updates() >= o_.bc_steps) {
    spdlog::info("BC pretraining done after {} updates (loss {:.4f})", agent_->bc_updates(), loss);
    client_->set_demo_fraction(o_.demo_fraction);
    publish_policy();
    checkpoint();
  }
  return true;
}

bool LearnerService::iterate(int timeout_ms) {
  if (diverged_ || shutdown_) return false;
  client_->poll();
  node_.spin_once(0);
  const double now = mono_s();
  if (checkpoint_req_) {
    checkpoint_req_ = false;
    checkpoint();
  }
  report(now, false);
  if (paused_) {
    node_.spin_once(timeout_ms);
    return true;
  }
  try {
    if (agent_->bc_updates() < o_.bc_steps) {
      bc_phase(timeout_ms);
      node_.spin_once(0);
      return true;
    }
    if (!gate_.allows(agent_->updates(), env_steps_)) {  // wait for data: no over-fitting
      wait_start_s_ = -1;
      node_.spin_once(timeout_ms);
      return true;
    }
    auto b = client_->try_take();
    if (!b) {
      if (wait_start_s_ < 0) wait_start_s_ = now;
      node_.spin_once(timeout_ms);
      return true;
    }
    const double t0 = mono_s();
    if (wait_start_s_ >= 0) w_.wait_s += t0 - wait_start_s_;
    wait_start_s_ = -1;
    std::string why;
    if (!from_batch(*b, sac_.spec, tb_, &why)) {
      ++bad_batches_;
      if (why != last_bad_reason_) spdlog::warn("dropped a batch: {}", why);
      last_bad_reason_ = why;
      return true;
    }
    // The replay promises demo_count(B, p_d) demos per batch; count batches that fall short.
    const float pd = b->demo_fraction;
    if (tb_.demos < demo_count(tb_.size, pd)) ++demo_short_;
    UpdateInfo info = agent_->update(tb_);
    if (o_.prioritized) client_->update_priorities(tb_.ids, info.td_error);
    w_.update_s += mono_s() - t0;
    ++w_.n;
    w_.critic += info.critic_loss;
    w_.q1 += info.q1_mean;
    w_.q2 += info.q2_mean;
    w_.target += info.target_mean;
    w_.clipped += info.clipped_fraction;
    w_.demo_frac += double(tb_.demos) / tb_.size;
    w_.bonus += tb_.mean_bonus;
    if (info.actor_updated) {
      ++w_.actor_n;
      w_.actor += info.actor_loss;
      w_.alpha += info.alpha_loss;
      w_.entropy += info.entropy;
    }
    const int64_t u = agent_->updates();
    if (o_.publish_every > 0 && u % o_.publish_every == 0) publish_policy();
    if (o_.checkpoint_every > 0 && u % o_.checkpoint_every == 0) checkpoint();
  } catch (const DivergedError& e) {
    diverged_ = true;
    spdlog::error("{}; the last good checkpoint is kept", e.what());
    report(mono_s(), true);
    return false;
  }
  return true;
}

std::vector<std::pair<std::string, double>> LearnerService::stats_snapshot(double now_s) {
  const double dt = std::max(1e-9, now_s - last_report_s_);
  auto avg = [](double s, int n) { return n > 0 ? s / n : std::nan(""); };
  const BatchClientStats& bs = client_->stats();
  return {
      {"updates", double(agent_->updates())},
      {"bc_updates", double(agent_->bc_updates())},
      {"env_steps", double(env_steps_)},
      {"policy_version", double(policy_version_)},
      {"updates_per_s", w_.n / dt},
      {"update_ms", avg(w_.update_s * 1e3, w_.n)},
      {"batch_wait_ms", avg(w_.wait_s * 1e3, w_.n)},
      {"critic_loss", avg(w_.critic, w_.n)},
      {"actor_loss", avg(w_.actor, w_.actor_n)},
      {"alpha_loss", avg(w_.alpha, w_.actor_n)},
      {"q1_mean", avg(w_.q1, w_.n)},
      {"q2_mean", avg(w_.q2, w_.n)},
      {"target_mean", avg(w_.target, w_.n)},
      {"clipped_fraction", avg(w_.clipped, w_.n)},
      {"entropy", avg(w_.entropy, w_.actor_n)},
      {"temperature", double(agent_->temperature())},
      {"demo_fraction_seen", avg(w_.demo_frac, w_.n)},
      {"mean_bonus", avg(w_.bonus, w_.n)},
      {"bc_loss", avg(w_.bc_loss, w_.bc_n)},
      {"bad_batches", double(bad_batches_)},
      {"demo_short_batches", double(demo_short_)},
      {"batches_completed", double(bs.completed)},
      {"batches_abandoned", double(bs.abandoned)},
      {"batch_rerequests", double(bs.rerequests)},
      {"diverged", diverged_ ? 1.0 : 0.0},
  };
}

void LearnerService::report(double now_s, bool force) {
  heartbeat_.set_state(diverged_ ? "stopping" : paused_ ? "paused" : "running");
  heartbeat_.set_detail("updates " + std::to_string(agent_->updates()) + " env " + std::to_string(env_steps_) +
                        " policy v" + std::to_string(policy_version_));
  heartbeat_.tick();
  if (!force && now_s - last_report_s_ < o_.stats_period_s) return;
  auto values = stats_snapshot(now_s);
  publish_stats(node_, "learner", values);
  std::vector<std::pair<std::string, double>> finite;
  for (auto& kv : values)
    if (std::isfinite(kv.second)) finite.push_back(kv);
  db_.write_metrics(now_us(), agent_->updates(), finite);
  w_ = Window();
  last_report_s_ = now_s;
}

int LearnerService::run() {
  heartbeat_.set_state("running");
  while (!stop_requested() && iterate(5)) {
  }
  if (diverged_) return 1;
  checkpoint();  // SIGTERM / shutdown: the final state
  heartbeat_.set_state("stopping");
  heartbeat_.tick(true);
  return 0;
}

}  // namespace lane::learner
