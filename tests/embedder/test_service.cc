// The service over the in-memory bus: transitions in, bonuses and status out, a NaN record
// rejected with nothing published for it, and resume from the SQLite checkpoint; `fit` replays
// the same schedule on a record file.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <optional>
#include <set>
#include <vector>

#include "core/bus/batch_codec.h"
#include "core/bus/channels.h"
#include "core/clock.h"
#include "core/bus/policy_transfer.h"
#include "core/bus/node.h"
#include "core/nn/serialize.h"
#include "core/store/sqlite.h"
#include "core/bus/transport.h"
#include "core/store/record_db.h"
#include "embedder/checkpoint.h"
#include "embedder/e2c.h"
#include "embedder/fit.h"
#include "embedder/service.h"
#include "embedder/tools.h"
#include "lane/bonus_t.hpp"
#include "lane/embedder_status_t.hpp"
#include "replay/replay_store.h"
#include "replay/service.h"
#include "replay/synthetic.h"

namespace lane::embedder {
namespace {

transition_t record(int actor, int64_t ep, int step, float x, float y, bool demo, bool terminal) {
  transition_t t{};
  t.actor_id = actor;
  t.episode_id = ep;
  t.step = step;
  t.is_demo = demo;
  t.terminal = terminal;
  t.action_dim = 2;
  t.action = {0.1f, -0.1f};
  t.n_cameras = 0;
  t.height = t.width = 0;
  t.image_bytes = 0;
  t.proprio_dim = 2;
  t.proprio = {x, y};
  return t;
}

// One demo of 4 steps along x, then 24 env steps of an episode near the demo.
void publish_demo_and_episode(Node& client) {
  for (int t = 0; t <= 4; ++t) {
    auto r = record(-1, 0, t, 0.25f * t, 0, true, t == 4);
    client.publish(channel::kTransition, r);
  }
  for (int t = 0; t <= 24; ++t) {
    auto r = record(0, 1, t, 0.04f * t, 0.01f * (t % 3), false, false);
    client.publish(channel::kTransition, r);
  }
}

// 2-d state features, a small model, a round every 20 env steps.
EmbedderConfig small_state_config() {
  EmbedderConfig c;
  c.features = "state";
  c.state_dim = 2;
  c.action_dim = 2;
  c.hidden = 16;
  c.layers = 1;
  c.embed_every = 20;
  c.embed_iters = 40;
  c.batch = 16;
  return c;
}

TEST(EmbedderService, BonusesStatusRejectAndResume) {
  const std::string db = ::testing::TempDir() + "lane_embedder_service_test.db";
  std::remove(db.c_str());
  EmbedderConfig c = small_state_config();
  c.db = db;
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport ts(bus), tc(bus);
  Node svc_node(ts, "embedder"), client(tc, "test");
  std::vector<bonus_t> bonuses;
  std::vector<embedder_status_t> status;
  client.subscribe<bonus_t>(channel::kBonus, [&](const bonus_t& b) { bonuses.push_back(b); }, 4096);
  client.subscribe<embedder_status_t>(channel::kEmbedder, [&](const embedder_status_t& s) { status.push_back(s); }, 64);
  int64_t saved_steps = 0;
  std::vector<uint8_t> saved_moments, saved_params;
  {
    EmbedderService svc(svc_node, c);
    svc.start(false);
    publish_demo_and_episode(client);
    auto bad = record(0, 2, 1, NAN, 0, false, false);
    client.publish(channel::kTransition, bad);
    for (int i = 0; i < 200 && status.empty(); ++i) {
      svc.step(0);
      client.spin_once(0);
    }
    ASSERT_EQ(status.size(), 1u);
    EXPECT_EQ(status[0].model_version, 1);
    EXPECT_EQ(status[0].n_demos, 1);
    EXPECT_EQ(status[0].n_transitions, 4 + 24);
    EXPECT_GT(status[0].epsilon, 0);
    EXPECT_EQ(svc.stats().rejected, 1u);
    // The relabel covers every transition, in parts of one model version; the NaN record never appears.
    std::set<std::tuple<int, int64_t, int>> keys;
    for (auto& b : bonuses) {
      EXPECT_EQ(b.model_version, 1);
      for (int i = 0; i < b.n; ++i) {
        keys.insert({b.actor_id[size_t(i)], b.episode_id[size_t(i)], b.step[size_t(i)]});
        EXPECT_GE(b.bonus[size_t(i)], 0);
        EXPECT_LE(b.bonus[size_t(i)], float(c.r_e));
        if (b.actor_id[size_t(i)] == -1 && b.step[size_t(i)] == 4) {
          EXPECT_EQ(b.bonus[size_t(i)], 0) << "goal state";
        }
        if (b.actor_id[size_t(i)] == -1 && b.step[size_t(i)] == 3) {
          EXPECT_NEAR(b.bonus[size_t(i)], 0.98f, 1e-6) << "one step before the goal, on the demo";
        }
      }
    }
    EXPECT_EQ(keys.size(), 28u);
    EXPECT_EQ(keys.count({0, 2, 1}), 0u);
    // A new record gets a bonus from the current model at once.
    bonuses.clear();
    auto late = record(0, 1, 25, 0.5f, 0, false, false);
    client.publish(channel::kTransition, late);
    svc.step(0);
    client.spin_once(0);
    ASSERT_EQ(bonuses.size(), 1u);
    EXPECT_EQ(bonuses[0].n, 1);
    EXPECT_EQ(bonuses[0].step[0], 25);
    saved_steps = svc.embedder().trainer().optimizer_steps();
    saved_moments = svc.embedder().trainer().optimizer_state();
    saved_params = nn::serialize_params(svc.embedder().params());
    EXPECT_GT(saved_steps, 0);
  }
  // Restart: the checkpoint restores model version 1, its parameters and the optimizer's moments.
  MemoryTransport ts2(bus);
  Node node2(ts2, "embedder");
  EmbedderService svc2(node2, c);
  svc2.start(false);
  EXPECT_EQ(svc2.embedder().status().model_version, 1);
  EXPECT_EQ(svc2.embedder().trainer().optimizer_steps(), saved_steps);
  EXPECT_EQ(svc2.embedder().trainer().optimizer_state(), saved_moments);
  EXPECT_EQ(nn::serialize_params(svc2.embedder().params()), saved_params);
  // A damaged optimizer state does not stop a restart: the model loads, the moments start fresh.
  {
    Db raw(db);
    raw.exec("UPDATE embedder_optimizer SET state = x'0102'");
  }
  MemoryTransport ts4(bus);
  Node node4(ts4, "embedder");
  EmbedderService svc4(node4, c);
  svc4.start(false);
  EXPECT_EQ(svc4.embedder().status().model_version, 1);
  EXPECT_EQ(svc4.embedder().trainer().optimizer_steps(), 0);
  EXPECT_EQ(nn::serialize_params(svc4.embedder().params()), saved_params);
  // A config whose features differ from the checkpoint is refused.
  EmbedderConfig c3 = c;
  c3.state_dim = 3;
  MemoryTransport ts3(bus);
  Node node3(ts3, "embedder");
  EmbedderService svc3(node3, c3);
  EXPECT_THROW(svc3.start(false), ConfigError);
  // So is one that selects another camera than the checkpoint's (same feature size).
  EmbedderConfig c5 = c;
  c5.camera = 1;
  MemoryTransport ts5(bus);
  Node node5(ts5, "embedder");
  EmbedderService svc5(node5, c5);
  EXPECT_THROW(svc5.start(false), ConfigError);
  std::remove(db.c_str());
}

// A replay of 1 camera 4 x 4, 2-d actions and proprio, committing at once (the services' tests).
replay::ReplayOptions small_replay_options(const std::string& db_path) {
  replay::ReplayOptions ro;
  ro.db_path = db_path;
  ro.commit_ms = 0;
  ro.n_cameras = 1;
  ro.height = ro.width = 4;
  ro.action_dim = ro.proprio_dim = 2;
  return ro;
}

// The embedder's node steps the replay service before it handles its own messages, so the
// embedder's blocking scans get answers on one thread.
class ReplayPumpingTransport : public MemoryTransport {
 public:
  ReplayPumpingTransport(std::shared_ptr<MemoryBus> bus, replay::ReplayService*& replay)
      : MemoryTransport(std::move(bus)), replay_(replay) {}
  int handle(int timeout_ms) override {
    if (replay_) replay_->step(0);
    return MemoryTransport::handle(timeout_ms);
  }

 private:
  replay::ReplayService*& replay_;
};

// rescan(): a transition the embedder never received (stored by the replay alone) is fetched and
// bonused; a bonus the replay never received is published again; then nothing is stale.
// E2C (embedder.publish_planner): after a round the serving model and the demos' goal latent go
// out on LANE_POLICY as an LNE2 payload at the model's version, a planner actors can decode whose
// goal is the demo's last state's latent; it is re-sent every planner_republish_s (the same
// version, for actors that started later), and never without the option.
TEST(EmbedderService, PublishesTheE2cPlannerAfterARound) {
  for (bool on : {false, true}) {
    EmbedderConfig c = small_state_config();
    c.db = "";
    c.publish_planner = on;
    c.planner_republish_s = 0.1;
    auto bus = std::make_shared<MemoryBus>();
    MemoryTransport ts(bus), tc(bus);
    Node svc_node(ts, "embedder"), client(tc, "actor-0");
    PolicyReceiver receiver(client);
    std::vector<embedder_status_t> status;
    client.subscribe<embedder_status_t>(channel::kEmbedder, [&](const embedder_status_t& s) { status.push_back(s); },
                                        64);
    EmbedderService svc(svc_node, c);
    svc.start(false);
    publish_demo_and_episode(client);
    std::optional<std::pair<int64_t, std::vector<uint8_t>>> got;
    for (int i = 0; i < 200 && status.empty(); ++i) {
      svc.step(0);
      client.spin_once(0);
      if (auto p = receiver.take()) got = p;
    }
    ASSERT_EQ(status.size(), 1u);
    if (!on) {
      EXPECT_FALSE(got.has_value());
      continue;
    }
    ASSERT_TRUE(got.has_value());
    EXPECT_EQ(got->first, 1);  // the model version
    ASSERT_TRUE(is_e2c_model(got->second));
    E2cPolicy p = E2cPolicy::from_bytes(got->second, MppiOptions{});
    EXPECT_EQ(p.feature_spec().kind, "state");
    // The goal: the latent of the demo's last state (0.25 * 4, 0) under the serving model.
    nn::Matf mu;
    EmbedModel<float>::EncodeWorkspace ws;
    const float last[2] = {1.f, 0.f};
    svc.embedder().model().encode_mean(nn::CMap<float>(last, 2, 1), mu, ws);
    EXPECT_TRUE(p.goal().isApprox(mu, 1e-5f));
    // Re-sent after planner_republish_s: the receiver sees the same version again (stale).
    const uint64_t chunks = receiver.stats().chunks;
    const double until = mono_s() + 0.3;
    while (mono_s() < until) {
      svc.step(0);
      client.spin_once(0);
    }
    EXPECT_GT(receiver.stats().chunks, chunks);
    EXPECT_FALSE(receiver.take().has_value());
  }
}

// A restored checkpoint counts the env steps up to that checkpoint; a start-up scan brings the
// records stored after it, and the count becomes at least the online transitions cached (4 of
// steps 1-4 here; demo records and resets do not count), never less than the checkpoint's.
TEST(Embedder, CountsCachedStepsAfterAStartUpScan) {
  Embedder e(to_options(small_state_config()));
  for (int t = 0; t <= 2; ++t) e.add_transition(record(-1, 0, t, 0.1f * t, 0, true, t == 2), false);
  for (int t = 0; t <= 4; ++t) e.add_transition(record(0, 1, t, 0.1f * t, 0, false, false), false);
  EXPECT_EQ(e.env_steps(), 0);  // not from the stream
  e.restore(1, 2);
  EXPECT_EQ(e.env_steps(), 2);
  e.count_cached_steps();
  EXPECT_EQ(e.env_steps(), 4);
  e.restore(1, 10);
  e.count_cached_steps();
  EXPECT_EQ(e.env_steps(), 10);
}

// A scan page's tuple at step k carries o (step k - 1) but not the action that reached o: o is
// cached only when it is a reset (step 0), so a later link never makes a transition of a zero
// action. Tuples arriving out of order link up with their real actions (a resume's empty cache
// fetching mid-episode tuples by rescan threw "action has 0 dims" before).
TEST(Embedder, AddScanCachesMidEpisodeObservationsOnlyWithTheirAction) {
  Embedder e(to_options(small_state_config()));
  auto page = [](int step) {
    Batch b;
    b.action_dim = b.proprio_dim = 2;
    b.resize(1);
    b.ids[0] = 100 + step;
    b.actor_id[0] = 0;
    b.episode_id[0] = 7;
    b.step[0] = step;
    b.proprio = {0.1f * float(step - 1), 0};
    b.next_proprio = {0.1f * float(step), 0};
    b.actions = {float(step), -float(step)};
    return b;
  };
  std::vector<int64_t> reached;
  EXPECT_EQ(e.add_scan(page(3), &reached), 1) << "o' (step 3) only";
  EXPECT_TRUE(e.cache().contains({0, 7, 3}));
  EXPECT_FALSE(e.cache().contains({0, 7, 2}));
  EXPECT_EQ(e.add_scan(page(2), &reached), 1);
  EXPECT_FALSE(e.cache().contains({0, 7, 1}));
  EXPECT_EQ(e.cache().n_transitions(), 1u) << "2 -> 3";
  EXPECT_EQ(e.add_scan(page(1), &reached), 2) << "o is the reset: cached with o'";
  EXPECT_EQ(e.cache().n_transitions(), 3u);
  for (int step = 1; step <= 3; ++step) {
    const int64_t r = e.cache().find({0, 7, step});
    ASSERT_GE(r, 0);
    EXPECT_EQ(e.cache().action(r)[0], float(step));
    EXPECT_EQ(e.cache().action(r)[1], -float(step));
    EXPECT_EQ(e.cache().record(r).prev, e.cache().find({0, 7, step - 1}));
  }
  EXPECT_EQ(reached, (std::vector<int64_t>{e.cache().find({0, 7, 3}), e.cache().find({0, 7, 2}),
                                           e.cache().find({0, 7, 1})}));
}

// The embedder's node starts stepping the replay service only `after_s` seconds from now: a
// replay still opening a large store when the embedder asks for its scan (a resume).
class LateReplayTransport : public MemoryTransport {
 public:
  LateReplayTransport(std::shared_ptr<MemoryBus> bus, replay::ReplayService& replay, double after_s)
      : MemoryTransport(std::move(bus)), replay_(replay), from_s_(mono_s() + after_s) {}
  int handle(int timeout_ms) override {
    if (mono_s() >= from_s_) replay_.step(0);
    return MemoryTransport::handle(timeout_ms);
  }

 private:
  replay::ReplayService& replay_;
  double from_s_;
};

// The start-up scan asks until the replay answers (here after 2.5 s, past one request's 2 s) and
// caches the whole store over several pages, demos included; it used to give up after one
// unanswered request and train the next model on the live stream alone (a resume on stack: 575
// transitions, 0 demos, epsilon 0).
TEST(EmbedderService, StartUpScanWaitsForALateReplay) {
  const std::string dir = ::testing::TempDir() + "lane_embedder_late_replay";
  std::remove((dir + ".db").c_str());
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport tr(bus);
  Node replay_node(tr, "replay");
  replay::ReplayStore store(small_replay_options(dir + ".db"));
  replay::RecordShape shape{1, 4, 4, 2, 2};
  int64_t seq = 0;
  auto put = [&](int actor_id, int64_t ep, int step, bool demo) {
    transition_t t = replay::make_record(actor_id, ep, step, replay::SyntheticEpisode{30, false, demo}, shape);
    t.actor_epoch = 1;
    t.record_seq = demo ? step : seq++;
    store.submit(t);
  };
  for (int t = 0; t <= 4; ++t) put(-1, 0, t, true);
  for (int ep = 1; ep <= 3; ++ep)
    for (int t = 0; t <= 10; ++t) put(0, ep, t, false);
  store.commit();
  ASSERT_EQ(store.index().tuples(), 4u + 30u);
  replay::ReplayService rs(replay_node, store);
  LateReplayTransport te(bus, rs, 2.5);
  Node emb_node(te, "embedder");
  EmbedderConfig c = small_state_config();
  c.db.clear();
  c.scan_page = 8;  // several pages
  EmbedderService svc(emb_node, c);
  const double t0 = mono_s();
  svc.start(true);
  EXPECT_GE(mono_s() - t0, 2.5);
  EXPECT_EQ(svc.embedder().cache().size(), 5u + 33u);
  EXPECT_EQ(svc.embedder().cache().n_transitions(), 4u + 30u);
  EXPECT_EQ(svc.embedder().cache().demos().size(), 1u);
  std::remove((dir + ".db").c_str());
}

TEST(EmbedderService, RescanRecoversWhatTheBusLost) {
  const std::string dir = ::testing::TempDir() + "lane_embedder_rescan";
  std::remove((dir + ".db").c_str());
  EmbedderConfig c = small_state_config();
  c.rescan_s = 0;  // rescans called by hand
  c.db.clear();    // no checkpoints
  auto bus = std::make_shared<MemoryBus>();
  bool drop_bonus = false;
  bus->drop = [&](const std::string& ch) { return drop_bonus && ch == channel::kBonus; };
  replay::ReplayService* replay_service = nullptr;
  MemoryTransport tr(bus), ta(bus);
  ReplayPumpingTransport te(bus, replay_service);
  Node replay_node(tr, "replay"), emb_node(te, "embedder"), actor(ta, "actor");
  replay::ReplayStore store(small_replay_options(dir + ".db"));
  replay::ReplayService rs(replay_node, store);
  replay_service = &rs;
  EmbedderService svc(emb_node, c);
  svc.start(false);
  replay::RecordShape shape{1, 4, 4, 2, 2};
  int64_t seq = 0;
  auto make = [&](int actor_id, int64_t ep, int step, float x, bool demo) {
    transition_t t = replay::make_record(actor_id, ep, step, replay::SyntheticEpisode{30, false, demo}, shape);
    t.proprio = {x, 0.01f * float(step % 3)};
    t.actor_epoch = 1;
    t.record_seq = demo ? step : seq++;
    return t;
  };
  auto send = [&](transition_t t) { actor.publish(channel::kTransition, t); };
  for (int t = 0; t <= 4; ++t) send(make(-1, 0, t, 0.25f * t, true));
  for (int t = 0; t <= 24; ++t) send(make(0, 1, t, 0.04f * t, false));
  for (int i = 0; i < 400 && svc.embedder().status().model_version < 1; ++i) svc.step(0);
  ASSERT_EQ(svc.embedder().status().model_version, 1);
  for (int i = 0; i < 5; ++i) svc.step(0);  // the relabel's bonuses reach the replay
  EXPECT_EQ(store.index().tuples(), 4u + 24u);
  EXPECT_EQ(svc.rescan(), 0) << "every tuple has model 1's bonus";
  // Lost on the way to the embedder: episode 2, steps 0-2, stored by the replay alone (2 tuples).
  for (int t = 0; t <= 2; ++t) store.submit(make(0, 2, t, 0.3f, false));
  store.commit();
  // Lost on the way to the replay: the bonuses of episode 1's steps 25 and 26 (2 tuples).
  drop_bonus = true;
  for (int t = 25; t <= 26; ++t) send(make(0, 1, t, 0.5f, false));
  for (int i = 0; i < 5; ++i) svc.step(0);
  drop_bonus = false;
  EXPECT_EQ(store.index().tuples(), 28u + 2u + 2u);
  EXPECT_FALSE(svc.embedder().cache().contains({0, 2, 1}));
  const int64_t steps = svc.embedder().env_steps();
  EXPECT_EQ(svc.rescan(), 4);
  EXPECT_EQ(svc.stats().rescan_fetched, 2u);
  EXPECT_EQ(svc.embedder().env_steps(), steps + 2) << "steps 1 and 2 of episode 2 count for the schedule";
  EXPECT_TRUE(svc.embedder().cache().contains({0, 2, 0}));
  EXPECT_TRUE(svc.embedder().cache().contains({0, 2, 2}));
  for (int i = 0; i < 5; ++i) svc.step(0);
  EXPECT_EQ(svc.rescan(), 0) << "the re-published bonuses arrived";
  const int64_t r = store.index().find(replay::RecordKey{0, 2, 2});
  ASSERT_GE(r, 0);
  EXPECT_EQ(store.index().record(r)->bonus_version, 1);
  EXPECT_EQ(svc.stats().rescans, 3u);
  std::remove((dir + ".db").c_str());
}

// embedder.decoder=broadcast: the grid comes from the pixel features, survives the checkpoint
// spec, and is refused for features without a pixel layout; old specs decode to the MLP.
TEST(EmbedderConfig, BroadcastDecoderOptionsAndSpecs) {
  EmbedderConfig c;
  c.decoder = "broadcast";
  c.broadcast_hidden = 24;
  c.broadcast_layers = 3;
  const EmbedderOptions o = to_options(c);
  EXPECT_EQ(o.model.decoder_grid.views, 2);
  EXPECT_EQ(o.model.decoder_grid.height, 16);
  EXPECT_EQ(o.model.decoder_grid.width, 16);
  EXPECT_EQ(o.model.decoder_grid.dim(), 1536);
  EXPECT_EQ(o.model.broadcast_hidden, (std::vector<int>{24, 24, 24}));
  ModelSpec m = o.model;
  m.feature_dim = 1536;
  ModelSpec back;
  FeatureSpec f;
  decode_specs(encode_specs(m, o.features), back, f);
  EXPECT_EQ(back.decoder_grid.views, 2);
  EXPECT_EQ(back.decoder_grid.dim(), 1536);
  EXPECT_EQ(back.broadcast_hidden, m.broadcast_hidden);
  ModelSpec mlp = to_options(EmbedderConfig{}).model;
  mlp.feature_dim = 1536;
  back.decoder_grid.views = 5;
  decode_specs(encode_specs(mlp, o.features), back, f);
  EXPECT_EQ(back.decoder_grid.views, 0) << "a spec without decoder_grid is the MLP decoder";
  // One camera selected: the grid has one view; the selection survives the spec; a spec without
  // the key (older checkpoints) uses every camera; a camera beyond `cameras` is refused.
  c.camera = 1;
  const EmbedderOptions one = to_options(c);
  EXPECT_EQ(one.model.decoder_grid.views, 1);
  EXPECT_EQ(one.model.decoder_grid.dim(), 768);
  decode_specs(encode_specs(m, one.features), back, f);
  EXPECT_EQ(f.camera, 1);
  std::string old_spec = encode_specs(m, one.features);
  old_spec.erase(old_spec.find("camera=1\n"), 9);
  decode_specs(old_spec, back, f);
  EXPECT_EQ(f.camera, -1);
  c.camera = 2;
  EXPECT_THROW(to_options(c), ConfigError);
  c.camera = -1;
  c.features = "state";
  c.state_dim = 4;
  EXPECT_THROW(to_options(c), ConfigError);
}

// embedder.objective and features=policy: the InfoNCE weight and the ADM terms per objective, the
// two augmented views the contrast needs, and the policy features' keys (the policy database and
// its version survive the checkpoint spec; a spec without them, from older checkpoints, has none).
TEST(EmbedderConfig, ObjectivesAndPolicyFeatures) {
  EmbedderConfig c;
  EmbedderOptions o = to_options(c);
  EXPECT_TRUE(o.train.adm);
  EXPECT_EQ(o.train.contrastive, 0.0);
  c.objective = "adm_contrastive";
  o = to_options(c);
  EXPECT_TRUE(o.train.adm);
  EXPECT_EQ(o.train.contrastive, 1.0);
  c.objective = "contrastive";
  c.contrastive_tau = 0.5;
  o = to_options(c);
  EXPECT_FALSE(o.train.adm);
  EXPECT_EQ(o.train.contrastive_tau, 0.5);
  c.aug_views = 1;
  EXPECT_THROW(to_options(c), ConfigError);
  c.aug_views = 2;
  c.aug_pad = 0;
  EXPECT_THROW(to_options(c), ConfigError);
  c = EmbedderConfig{};
  c.features = "policy";
  EXPECT_THROW(to_options(c), ConfigError);  // no policy_db
  c.policy_db = "runs/x/lane.db";
  c.policy_version = 42;
  o = to_options(c);
  ModelSpec m, back;
  m.feature_dim = 32;
  FeatureSpec f;
  decode_specs(encode_specs(m, o.features), back, f);
  EXPECT_EQ(f.kind, "policy");
  EXPECT_EQ(f.policy_db, "runs/x/lane.db");
  EXPECT_EQ(f.policy_version, 42);
  std::string old_spec = encode_specs(m, o.features);
  old_spec.erase(old_spec.find("policy_db="));
  decode_specs(old_spec, back, f);
  EXPECT_EQ(f.policy_db, "");
  EXPECT_EQ(f.policy_version, -1);
  c.publish_planner = true;
  EXPECT_THROW(to_options(c), ConfigError);  // actors cannot plan on a policy database
}

TEST(CheckpointStore, KeepsTheNewestWithTheirOptimizerState) {
  const std::string db = ::testing::TempDir() + "lane_embedder_checkpoint_test.db";
  std::remove(db.c_str());
  {
    CheckpointStore store(db);
    EXPECT_FALSE(store.latest().has_value());
    for (int v = 1; v <= 3; ++v) {
      Checkpoint c;
      c.model_version = v;
      c.specs = "s";
      c.params = {uint8_t(v)};
      if (v != 3) c.optimizer = {uint8_t(10 + v), 7};
      c.optimizer_steps = 100 * v;
      store.save(c, 2);
    }
    const auto c = store.latest();
    ASSERT_TRUE(c.has_value());
    EXPECT_EQ(c->model_version, 3);
    EXPECT_TRUE(c->optimizer.empty()) << "saved without optimizer state: resume with fresh moments";
  }
  {
    Checkpoint c;
    c.model_version = 4;
    c.specs = "s";
    c.params = {4};
    c.optimizer = {14, 7};
    c.optimizer_steps = 400;
    CheckpointStore store(db);
    store.save(c, 2);
    const auto l = store.latest();
    ASSERT_TRUE(l.has_value());
    EXPECT_EQ(l->optimizer, (std::vector<uint8_t>{14, 7}));
    EXPECT_EQ(l->optimizer_steps, 400);
    Db raw(db);
    auto n = raw.prepare("SELECT COUNT(*) FROM embedder_optimizer");
    ASSERT_TRUE(n.step());
    EXPECT_EQ(n.col_int(0), 1) << "version 2's optimizer row went with its checkpoint (keep 2)";
  }
  std::remove(db.c_str());
}

// embedder.keep_every: models 1-20 at 300 env steps apart (v at 300 v), the newest 3 kept whole and
// the first of every 1,000 env steps kept too. The first of each floor(300 v / 1000): v = 1 (300),
// 4 (1,200), 7 (2,100), 10 (3,000), 14 (4,200), 17 (5,100), 20 (6,000); the optimizer state only
// of 18-20. Without keep_every only 18-20 remain.
TEST(CheckpointStore, KeepsTheFirstModelOfEveryKeepEveryEnvSteps) {
  for (const int64_t every : {int64_t(1000), int64_t(0)}) {
    const std::string db = ::testing::TempDir() + "lane_embedder_keep_every_test.db";
    std::remove(db.c_str());
    CheckpointStore store(db);
    for (int v = 1; v <= 20; ++v) {
      Checkpoint c;
      c.model_version = v;
      c.env_steps = 300 * v;
      c.specs = "s";
      c.params = {uint8_t(v)};
      c.optimizer = {uint8_t(v), 7};
      store.save(c, 3, every);
    }
    std::vector<int64_t> kept, steps;
    for (const auto& [v, s] : store.versions()) {
      kept.push_back(v);
      steps.push_back(s);
    }
    if (every > 0) {
      EXPECT_EQ(kept, (std::vector<int64_t>{1, 4, 7, 10, 14, 17, 18, 19, 20}));
      EXPECT_EQ(steps, (std::vector<int64_t>{300, 1200, 2100, 3000, 4200, 5100, 5400, 5700, 6000}));
      const auto c = store.version(4);
      ASSERT_TRUE(c.has_value());
      EXPECT_EQ(c->env_steps, 1200);
      EXPECT_EQ(c->params, (std::vector<uint8_t>{4}));
      EXPECT_TRUE(c->optimizer.empty()) << "a kept older model keeps its parameters only";
      EXPECT_FALSE(store.version(5).has_value());
      EXPECT_EQ(store.version(19)->optimizer, (std::vector<uint8_t>{19, 7}));
    } else {
      EXPECT_EQ(kept, (std::vector<int64_t>{18, 19, 20}));
    }
    EXPECT_EQ(store.latest()->model_version, 20);
    std::remove(db.c_str());
  }
}

// fit_records on a record file: one demo, two episodes of 24 env steps each and a NaN record.
// With embed_every 20 the rounds come at env steps 20 and 40 (the last 8 are cached, not trained
// on), the NaN record is counted as rejected, and the checkpoint loads as the tools load one.
TEST(Fit, ReplaysTheServiceScheduleOnARecordFile) {
  const std::string path = ::testing::TempDir() + "lane_embedder_fit_test.db", out = path + ".model";
  std::remove(path.c_str());
  std::remove(out.c_str());
  {
    RecordDb db(path);
    for (int t = 0; t <= 4; ++t) db.insert(record(-1, 0, t, 0.25f * t, 0, true, t == 4));
    for (int ep = 1; ep <= 2; ++ep)
      for (int t = 0; t <= 24; ++t) db.insert(record(0, ep, t, 0.04f * t, 0.01f * float(ep), false, false));
    db.insert(record(1, 9, 1, NAN, 0, false, false));
  }
  EmbedderConfig c = small_state_config();
  Embedder e(to_options(c));
  RecordDb db(path);
  std::vector<int64_t> versions;
  const FitReport r = fit_records(e, db, [&](const EmbedderStatus& s) { versions.push_back(s.model_version); });
  EXPECT_EQ(r.records, 5 + 2 * 25);
  EXPECT_EQ(r.rejected, 1);
  EXPECT_EQ(r.rounds, 2);
  EXPECT_EQ(e.env_steps(), 48);
  ASSERT_EQ(versions.size(), 2u);
  EXPECT_EQ(r.status.model_version, versions.back());
  EXPECT_GE(r.status.model_version, 1);
  EXPECT_GT(r.status.epsilon, 0);
  CheckpointStore(out).save(make_checkpoint(e), 1);
  const LoadedModel m = load_model(out);
  EXPECT_EQ(m.version, r.status.model_version);
  EXPECT_EQ(m.spec.feature_dim, 2);
  nn::Matf direct, w = nn::Matf::Zero(2, 1);
  e.latents({0}, direct);  // cache record 0: the demo's first state, (0, 0)
  EXPECT_TRUE(m.embed(w).isApprox(direct, 1e-5f)) << "the saved model is the serving model";
  std::remove(path.c_str());
  std::remove(out.c_str());
}

}  // namespace
}  // namespace lane::embedder
