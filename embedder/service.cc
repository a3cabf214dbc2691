#include "embedder/service.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <stdexcept>
#include <string>

#include "core/bus/batch_client.h"
#include "core/bus/channels.h"
#include "core/clock.h"
#include "core/nn/serialize.h"
#include "core/store/record_db.h"
#include "core/signals.h"
#include "embedder/e2c.h"
#include "lane/bonus_t.hpp"
#include "lane/embedder_status_t.hpp"

namespace lane::embedder {

EmbedderService::EmbedderService(Node& node, const EmbedderConfig& cfg)
    : node_(node), heartbeat_(node, "embedder"), cfg_(cfg), emb_(std::make_unique<Embedder>(to_options(cfg))) {
  if (!cfg.db.empty()) store_ = std::make_unique<CheckpointStore>(cfg.db);
}

void EmbedderService::start(bool scan_replay) {
  node_.subscribe<transition_t>(
      channel::kTransition, [this](const transition_t& t) { pending_.push_back(t); }, channel::kStreamQueue);
  if (store_) {
    if (auto c = store_->latest()) {
      ModelSpec m;
      FeatureSpec f;
      decode_specs(c->specs, m, f);
      if (m.feature_dim != emb_->feature_dim() || f.kind != cfg_.features)
        throw ConfigError("checkpoint in " + cfg_.db + " has " + f.kind + " features of " +
                          std::to_string(m.feature_dim) + " dims, config gives " + cfg_.features + " of " +
                          std::to_string(emb_->feature_dim()));
      if (f.camera != emb_->options().features.camera)
        throw ConfigError("checkpoint in " + cfg_.db + " uses camera " + std::to_string(f.camera) +
                          ", config gives embedder.camera=" + std::to_string(emb_->options().features.camera));
      const std::string decoder = m.decoder_grid.views > 0 ? "broadcast" : "mlp";
      if (decoder != cfg_.decoder)
        throw ConfigError("checkpoint in " + cfg_.db + " has the " + decoder + " decoder, config gives " + cfg_.decoder);
      nn::deserialize_params(c->params, emb_->params());
      emb_->restore(c->model_version, c->env_steps);
      if (!c->optimizer.empty()) {
        try {
          emb_->trainer().restore_optimizer(c->optimizer, c->optimizer_steps);
        } catch (const nn::FormatError& e) {  // the model loaded: train on with fresh moments
          emb_->trainer().reset_optimizer();
          spdlog::warn("checkpoint optimizer state not restored ({}); fresh optimizer moments", e.what());
        }
      }
      spdlog::info("resumed model version {} ({} env steps) from {}", c->model_version, c->env_steps, cfg_.db);
    }
  }
  if (!cfg_.demo_db.empty()) {
    RecordDb demos(cfg_.demo_db);
    int n = 0;
    demos.for_each(
        [&](int64_t, const transition_t& t) {
          n += emb_->add_transition(t, false) >= 0;
          return true;
        },
        0, -1, true);
    spdlog::info("loaded {} demo records from {}", n, cfg_.demo_db);
  }
  if (scan_replay) scan_replay_store();
  ingest_pending();
  if (emb_->status().model_version > 0) {
    publish_bonuses(emb_->relabel());
    publish_status();
    publish_planner(true);
  }
  next_rescan_s_ = mono_s() + cfg_.rescan_s;
}

void EmbedderService::scan_replay_store() {
  // The replay may still be opening a large store (a resume: seconds for gigabytes), or a page may
  // be lost: every page is asked for until it comes. Training on a partial cache would serve a
  // model of whatever the stream brings next (no demos, epsilon 0), so there is no fallback: a
  // replay silent for kPatienceS is an error the orchestrator sees.
  constexpr double kPatienceS = 300, kNoteS = 10;
  BatchClientOptions bo;
  bo.client = "embedder";
  bo.mode = batch_request_t::MODE_SCAN;
  BatchClient client(node_, bo);
  int64_t after = 0, added = 0, store_tuples = 0;
  const double t0 = mono_s();
  double answered_s = t0, next_note_s = t0 + kNoteS;
  heartbeat_.set_state("scanning");
  while (!stop_requested()) {
    heartbeat_.set_detail(std::to_string(added) + " records cached");
    heartbeat_.tick();
    auto page = client.scan(after, cfg_.scan_page, 2.0);
    const double now = mono_s();
    if (!page) {
      if (now - answered_s >= kPatienceS)
        throw std::runtime_error("replay scan: no answer from the replay for " + std::to_string(int(kPatienceS)) +
                                 " s after tuple " + std::to_string(after) + " (is lane-replay running on this bus?)");
      if (now >= next_note_s) {
        spdlog::warn("replay scan: no answer after tuple {} for {:.0f} s; asking again", after, now - answered_s);
        next_note_s = now + kNoteS;
      }
      continue;
    }
    answered_s = now;
    store_tuples = page->store_tuples;
    try {
      added += emb_->add_scan(*page);
    } catch (const FeatureError& e) {
      spdlog::error("replay scan: rejected a page: {}", e.what());
    }
    if (!page->ids.empty()) after = page->ids.back();
    if (page->scan_end || page->ids.empty()) break;
    if (now >= next_note_s) {
      spdlog::info("replay scan: {} records cached, at tuple {} ({} tuples stored)", added, after, store_tuples);
      next_note_s = now + kNoteS;
    }
  }
  spdlog::info("replay scan: {} records cached in {:.1f} s ({} tuples stored)", added, mono_s() - t0, store_tuples);
  emb_->count_cached_steps();
}

void EmbedderService::publish_planner(bool force) {
  if (!cfg_.publish_planner || emb_->status().model_version == 0 || emb_->demo_latents().size() == 0) return;
  if (!force && mono_s() < next_planner_s_) return;
  if (!planner_pub_) planner_pub_ = std::make_unique<PolicyPublisher>(node_);
  // Encoded after each round (force), re-sent as they are in between.
  if (force || planner_bytes_.empty()) {
    planner_bytes_ = encode_e2c_model(emb_->model(), emb_->options().features, demo_goal_latent(emb_->demo_latents()));
    if (store_)
      store_->save_planner({emb_->status().model_version, now_us(), emb_->status().train_iters, emb_->env_steps(),
                            planner_bytes_},
                           cfg_.keep_checkpoints);
  }
  const std::vector<uint8_t>& bytes = planner_bytes_;
  const int chunks = planner_pub_->publish(emb_->status().model_version, bytes);
  if (force)
    spdlog::info("published the E2C planner v{} ({} bytes, {} chunks)", emb_->status().model_version, bytes.size(),
                 chunks);
  next_planner_s_ = mono_s() + cfg_.planner_republish_s;
}

int64_t EmbedderService::rescan() {
  const int64_t version = emb_->status().model_version;
  BatchClientOptions bo;
  bo.client = "embedder";
  BatchClient client(node_, bo);
  std::vector<int64_t> bonus_records, fetch_ids;
  int64_t after = 0, stale = 0;
  constexpr int kKeysPage = 4096;  // keys only, ~40 bytes a tuple; the replay's default max_batch
  for (;;) {
    auto page = client.scan_stale(after, kKeysPage, version, 2.0);
    if (!page) {
      spdlog::warn("rescan: no answer from the replay after tuple {}; next try in {} s", after, cfg_.rescan_s);
      return -1;
    }
    for (size_t i = 0; i < page->size(); ++i) {
      const RecordKey k{page->actor_id[i], page->episode_id[i], page->step[i]};
      const int64_t r = emb_->cache().find(k);
      if (r >= 0 && emb_->cache().record(r).prev >= 0) bonus_records.push_back(r);
      else if (fetch_ids.size() < size_t(cfg_.scan_page)) fetch_ids.push_back(page->ids[i]);
    }
    stale += int64_t(page->size());
    if (!page->ids.empty()) after = page->ids.back();
    if (page->scan_end || page->ids.empty()) break;
  }
  int64_t fetched = 0;
  for (const int64_t id : fetch_ids) {  // tuple id = record id of o': the scan after id - 1 starts there
    auto page = client.scan(id - 1, 1, 2.0);
    if (!page) break;  // the rest next time
    try {
      emb_->add_scan(*page, &bonus_records, true);
      fetched += int64_t(page->size());
    } catch (const FeatureError& e) {
      ++stats_.rejected;
      spdlog::error("rescan: rejected tuple {}: {}", id, e.what());
    }
  }
  ++stats_.rescans;
  stats_.rescan_stale += uint64_t(stale);
  stats_.rescan_fetched += uint64_t(fetched);
  if (stale > 0) {
    publish_bonuses(emb_->bonus_now(bonus_records));
    spdlog::info("rescan: {} tuples without a model {} bonus, {} fetched from the replay; re-bonused", stale, version,
                 fetched);
  }
  return stale;
}

void EmbedderService::ingest_pending() {
  std::vector<int64_t> added;
  for (const auto& t : pending_) {
    try {
      const int64_t i = emb_->add_transition(t, true);
      if (i < 0) {
        ++stats_.duplicates;
      } else {
        ++stats_.records;
        added.push_back(i);
      }
    } catch (const FeatureError& e) {
      ++stats_.rejected;
      spdlog::error("rejected record actor {} episode {} step {}: {}", t.actor_id, t.episode_id, t.step, e.what());
    }
  }
  pending_.clear();
  if (!added.empty()) publish_bonuses(emb_->bonus_now(added));
}

void EmbedderService::step(int timeout_ms) {
  node_.spin_once(timeout_ms);
  heartbeat_.set_state(emb_->training() ? "training" : "running");
  heartbeat_.set_detail("model v" + std::to_string(emb_->status().model_version) + " epsilon " +
                        std::to_string(emb_->status().epsilon));
  heartbeat_.tick();
  ingest_pending();
  publish_planner(false);
  const auto& st = emb_->status();
  // Re-sent every 5 s: after the first round (E2C actors), and from the start when the actors are
  // paced to the serve points (a restarted actor learns the pace).
  if ((st.model_version + st.rejected_models > 0 || emb_->pace_steps() >= 0) && mono_s() >= next_status_s_)
    publish_status();
  release_stalled_hold();
  if (cfg_.rescan_s > 0 && emb_->status().model_version > 0 && mono_s() >= next_rescan_s_) {
    rescan();
    next_rescan_s_ = mono_s() + cfg_.rescan_s;
  }
  const double until = mono_s() + cfg_.slice_ms / 1000.0;
  bool ended = false;
  const int64_t rejected = emb_->status().rejected_models;
  while (!ended && mono_s() < until && (emb_->training() || emb_->round_due() || emb_->serve_due()))
    ended = emb_->work(10);
  if (ended && emb_->status().rejected_models > rejected) {
    const auto& s = emb_->status();
    spdlog::warn("round rejected: the trained latent collapsed (spread {:.4f} < embedder.min_spread {}); "
                 "still serving model {} ({} rejected so far)",
                 s.spread, emb_->options().min_spread, s.model_version, s.rejected_models);
    publish_status();
  } else if (ended) {
    ++stats_.rounds;
    const auto all = emb_->relabel();
    publish_bonuses(all);
    publish_status();
    save_checkpoint();
    publish_planner(true);
    next_rescan_s_ = mono_s() + cfg_.rescan_s;  // give the relabelled bonuses time to arrive
    const auto& s = emb_->status();
    spdlog::info("model {}: {} iters, recon mse {:.5f}, epsilon {:.4f}, near {:.3f}, spread {:.3f}, {} transitions, "
                 "{} demos, {} oldest online records dropped at replay.capacity", s.model_version, s.train_iters,
                 s.loss.recon_mse, s.epsilon, s.near_fraction, s.spread, s.n_transitions, s.n_demos,
                 emb_->evicted_records());
  }
}

void EmbedderService::release_stalled_hold() {
  const double now = mono_s();
  if (emb_->env_steps() != last_env_steps_ || !emb_->holding()) {
    last_env_steps_ = emb_->env_steps();
    last_step_s_ = now;
    return;
  }
  if (emb_->serve_due() || now - last_step_s_ < cfg_.hold_timeout_s) return;
  spdlog::warn("no env step for {:.0f} s at {} of the {} the held model waits for (an actor lost?): serving it now",
               now - last_step_s_, emb_->env_steps(), emb_->pace_steps());
  emb_->release_hold();
  ++stats_.early_serves;
}

void EmbedderService::run() {
  while (!stop_requested()) step(emb_->training() ? 0 : 20);
}

void EmbedderService::publish_bonuses(const std::vector<BonusEntry>& b) {
  if (b.empty()) return;
  const size_t chunk = size_t(std::max(1, cfg_.bonus_chunk));
  const int parts = int((b.size() + chunk - 1) / chunk);
  for (int p = 0; p < parts; ++p) {
    bonus_t m;
    m.model_version = emb_->status().model_version;
    const size_t lo = size_t(p) * chunk, hi = std::min(b.size(), lo + chunk);
    m.n = int32_t(hi - lo);
    for (size_t i = lo; i < hi; ++i) {
      m.actor_id.push_back(b[i].key.actor_id);
      m.episode_id.push_back(b[i].key.episode_id);
      m.step.push_back(b[i].key.step);
      m.bonus.push_back(b[i].bonus);
    }
    m.part = p;
    m.parts = parts;
    if (node_.publish(channel::kBonus, m) == 0) ++stats_.bonus_messages;
  }
}

void EmbedderService::publish_status() {
  constexpr double kStatusEvery_s = 5.0;
  next_status_s_ = mono_s() + kStatusEvery_s;
  const auto& s = emb_->status();
  embedder_status_t m;
  m.model_version = s.model_version;
  m.epsilon = float(s.epsilon);
  m.recon_loss = float(s.loss.recon_mse);
  m.kl_loss = float(s.loss.kl_prior);
  m.dynamics_loss = float(s.loss.dynamics);
  m.near_fraction = float(s.near_fraction);
  m.n_transitions = s.n_transitions;
  m.n_demos = s.n_demos;
  m.train_iters = s.train_iters;
  m.latent_spread = float(s.spread);
  m.rejected_models = s.rejected_models;
  m.pace_steps = emb_->pace_steps();
  if (node_.publish(channel::kEmbedder, m) == 0) ++stats_.status_messages;
}

Checkpoint make_checkpoint(Embedder& e) {
  Checkpoint c;
  c.model_version = e.status().model_version;
  c.env_steps = e.env_steps();
  c.epsilon = e.status().epsilon;
  c.specs = encode_specs(e.model().spec(), e.options().features);
  c.params = nn::serialize_params(e.params());
  c.optimizer = e.trainer().optimizer_state();
  c.optimizer_steps = e.trainer().optimizer_steps();
  return c;
}

void EmbedderService::save_checkpoint() {
  if (store_) store_->save(make_checkpoint(*emb_), cfg_.keep_checkpoints, cfg_.keep_every);
}

}  // namespace lane::embedder
