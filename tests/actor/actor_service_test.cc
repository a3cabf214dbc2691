// lane-actor's loop in one process over the in-memory bus, with the real reach task (state only,
// no rendering): every step goes out with contiguous record_seq and is resent until acked;
// policies signed with another key, bad bytes or wrong shapes are refused and the last good one
// kept; "evaluate" runs deterministic episodes that publish no transitions; a second actor-<id>
// process (heartbeats) or a newer epoch of the id (acks) stops this one.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>

#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <map>
#include <thread>

#include "actor/actor_claim.h"
#include "actor/actor_service.h"
#include "actor/learned_policy.h"
#include "actor/planner_config.h"
#include "core/bus/channels.h"
#include "core/config.h"
#include "core/bus/policy_transfer.h"
#include "core/bus/control.h"
#include "core/store/policy_store.h"
#include "core/policy/tdmpc_model.h"
#include "embedder/checkpoint.h"
#include "embedder/e2c.h"
#include "core/signals.h"
#include "lane/episode_t.hpp"
#include "lane/transition_t.hpp"

namespace lane {
namespace {

EnvConfig state_env() {
  EnvConfig e;
  e.task = "reach";
  e.render = false;
  e.proprio = "pose";
  return e;
}

ActorConfig quick_actor() {
  ActorConfig a;
  a.id = 1;
  a.max_steps = 70;
  a.eval_every = 0;
  a.sync_with_learner = false;
  a.resend_timeout_s = 0.05;
  return a;
}

// A bus peer standing in for the replay (acks) and the learner (policies).
struct Peer {
  std::shared_ptr<MemoryBus> bus = std::make_shared<MemoryBus>();
  MemoryTransport t{bus};
  MacKey key = MacKey::generate();
  Node node{t, "peer", key};
  PolicyPublisher policies{node, 1000};
  std::map<int64_t, int> sends_of_seq;
  std::vector<transition_t> records;
  std::vector<episode_t> episodes;
  bool ack = true;
  Peer() {
    node.subscribe<transition_t>(channel::kTransition, [this](const transition_t& r) {
      if (++sends_of_seq[r.record_seq] == 1) records.push_back(r);
    }, 100000);
    node.subscribe<episode_t>(channel::kEpisode, [this](const episode_t& e) { episodes.push_back(e); }, 1000);
  }
  void publish_policy(int64_t version, const std::vector<uint8_t>& bytes) { policies.publish(version, bytes); }
};

// A small random policy: from state (cameras 0) or from `cameras` images of size x size.
std::vector<uint8_t> policy_bytes(int proprio_dim, int action_dim = 7, int cameras = 0, int size = 64) {
  PolicySpec s;
  s.n_cameras = cameras;
  s.height = s.width = size;
  s.filters = 8;
  s.proprio_dim = proprio_dim;
  s.action_dim = action_dim;
  s.hidden = 16;
  auto actor = make_policy_actor(s);
  std::mt19937 rng(1);
  actor.init(rng);
  if (!s.pixels()) return encode_policy(s, actor.params());
  auto encoder = make_policy_encoder(s);
  encoder.init(rng);
  return encode_policy(s, nn::join(encoder.params(), actor.params()));
}

TEST(ActorService, PublishesEveryStepContiguouslyAndResendsUntilAcked) {
  Peer peer;
  MemoryTransport t(peer.bus);
  Node node(t, "actor-1", peer.key);
  // Drop 30% of transition publishes at random: they must come back as resends.
  std::mt19937 loss(7);
  peer.bus->drop = [&](const std::string& ch) {
    return ch == channel::kTransition && std::uniform_real_distribution<>(0, 1)(loss) < 0.3;
  };
  auto env = make_env(state_env());
  ActorService actor(node, std::move(env), quick_actor());
  // The peer acks on every delivery of records (highest contiguous seq it holds).
  // Run the actor a few episodes, interleaving the peer.
  int64_t highest = -1;
  auto serve = [&] {
    peer.node.spin_once(0);
    while (peer.sends_of_seq.count(highest + 1)) ++highest;
    ack_t a;
    a.n = 1;
    a.actor_id = {1};
    a.actor_epoch = {actor.outbox().options().actor_epoch};
    a.acked_seq = {highest};
    peer.node.publish(channel::kAck, a);
  };
  for (int i = 0; i < 3; ++i) {
    actor.run_episode(false);
    serve();
  }
  // No more acting: resends (every 50 ms) fill the holes, acks empty the outbox.
  for (int i = 0; i < 40 && !actor.outbox().empty(); ++i) {
    actor.drain(0.1);
    serve();
  }
  actor.drain(0.1);
  ASSERT_GE(peer.records.size(), 93u);  // 3 episodes of 30 steps + 3 reset records at least
  EXPECT_GT(actor.outbox().resends(), 0u);
  // Contiguous: every seq 0..highest was received, with step 0 opening each episode.
  EXPECT_TRUE(actor.outbox().empty());
  EXPECT_EQ(static_cast<int64_t>(peer.sends_of_seq.size()), highest + 1);
  for (int64_t s = 0; s <= highest; ++s) EXPECT_TRUE(peer.sends_of_seq.count(s)) << s;
  for (const auto& r : peer.records) {
    EXPECT_EQ(r.actor_id, 1);
    EXPECT_FALSE(r.is_demo);
    EXPECT_TRUE(r.images.empty());  // rendering off
    EXPECT_EQ(r.action.size(), 7u);
    EXPECT_EQ(r.proprio.size(), 8u);  // tool xyz, quaternion, gripper width
  }
}

TEST(ActorService, RefusesBadPoliciesKeepsTheLastGoodOne) {
  Peer peer;
  MemoryTransport t(peer.bus);
  Node node(t, "actor-1", peer.key);
  ActorConfig cfg = quick_actor();
  auto env = make_env(state_env());
  const int proprio = env->proprio_dim();
  ActorService actor(node, std::move(env), cfg);

  auto good = policy_bytes(proprio);
  peer.publish_policy(1, good);
  actor.pump(0);
  EXPECT_EQ(actor.policy_version(), 1);

  auto good2 = policy_bytes(proprio);
  Node mallory(peer.t, "learner", MacKey::generate());  // another key: its chunks never verify
  PolicyPublisher(mallory, 1000).publish(1000, good2);
  actor.pump(0);
  EXPECT_EQ(actor.policy_version(), 1);
  EXPECT_GT(node.rejected(Reject::kBadMac), 0u);

  auto wrong_shape = policy_bytes(proprio + 3);
  peer.publish_policy(3, wrong_shape);
  actor.pump(0);
  EXPECT_EQ(actor.policy_version(), 1);

  std::vector<uint8_t> junk(300, 7);
  peer.publish_policy(4, junk);
  actor.pump(0);
  EXPECT_EQ(actor.policy_version(), 1);
  EXPECT_EQ(actor.counters().policies_refused, 2);

  peer.publish_policy(5, good2);
  actor.pump(0);
  EXPECT_EQ(actor.policy_version(), 5);
  EXPECT_EQ(actor.counters().policies_accepted, 2);
}

// A small random TD-MPC model from state (LNTM bytes, as the learner publishes it).
std::vector<uint8_t> tdmpc_model_bytes(int proprio_dim) {
  TdmpcSpec s;
  s.obs.n_cameras = 0;
  s.obs.proprio_dim = proprio_dim;
  s.obs.action_dim = 7;
  s.latent_dim = 8, s.enc_dim = 16, s.mlp_dim = 16;
  TdmpcModel<float> m(s);
  std::mt19937 rng(3);
  m.init(rng);
  return encode_tdmpc_model(s, m);
}

// MoDem at the actor: with seeding configured no training step is taken before a policy arrives;
// a TD-MPC model (LNTM) is accepted when it fits the env, refused when it does not or its bytes are
// damaged; the run's seeding share acts with pi + noise, then every step is planned (MPPI).
TEST(ActorService, SeedsWithTheModelsPolicyThenPlans) {
  auto env0 = make_env(state_env());
  const int proprio = env0->proprio_dim();
  ActorConfig cfg = quick_actor();
  cfg.count = 2;
  cfg.seed_steps = 60;  // the run's; this actor (id 1 of 2) seeds for 30 = one reach episode
  cfg.seed_noise = 0.05;
  cfg.planner.samples = 16, cfg.planner.elites = 4, cfg.planner.iterations = 2;
  cfg.plan.horizon = 2;
  {  // no policy yet: the actor waits (stopped here by a shutdown), it takes no training step
    Peer peer;
    MemoryTransport t(peer.bus);
    Node node(t, "actor-1", peer.key);
    ActorService actor(node, std::move(env0), cfg);
    publish_control(peer.node, "shutdown", "actor");
    actor.run_episode(false);
    peer.node.spin_once(0);
    EXPECT_EQ(actor.counters().env_steps, 0);
    for (auto& r : peer.records) EXPECT_EQ(r.step, 0);  // at most the reset record
  }
  Peer peer;
  MemoryTransport t(peer.bus);
  Node node(t, "actor-1", peer.key);
  ActorService actor(node, make_env(state_env()), cfg);
  peer.publish_policy(1, tdmpc_model_bytes(proprio + 2));  // reads 10 proprio values: refused
  actor.pump(0);
  auto damaged = tdmpc_model_bytes(proprio);
  damaged.resize(damaged.size() - 5);
  peer.publish_policy(2, damaged);
  actor.pump(0);
  EXPECT_EQ(actor.policy_version(), -1);
  EXPECT_EQ(actor.counters().policies_refused, 2);
  peer.publish_policy(3, tdmpc_model_bytes(proprio));
  actor.pump(0);
  EXPECT_EQ(actor.policy_version(), 3);
  actor.run_episode(false);  // the seeding share: pi(z) + noise, nothing planned
  EXPECT_EQ(actor.counters().env_steps, 30);
  EXPECT_EQ(actor.counters().planned_steps, 0);
  actor.run_episode(false);  // interactive: every step planned
  EXPECT_EQ(actor.counters().env_steps, 60);
  EXPECT_EQ(actor.counters().planned_steps, 30);
  peer.node.spin_once(0);
  for (auto& r : peer.records) {
    EXPECT_EQ(r.policy_version, 3);
    for (float a : r.action) EXPECT_LE(std::abs(a), 1.f);
  }
  peer.publish_policy(4, policy_bytes(proprio));  // a SAC policy replaces the model
  actor.pump(0);
  EXPECT_EQ(actor.policy_version(), 4);
  actor.run_episode(false);
  EXPECT_EQ(actor.counters().planned_steps, 30);
}

// TD-MPC's seeding (actor.seed_uniform): the seeding share acts uniformly at random in [-1, 1]
// without waiting for a policy, and a model held meanwhile changes none of those actions (the same
// actor with and without one takes the same steps); past the share every step is planned.
TEST(ActorService, UniformSeedingActsAtRandomWhateverIsHeldThenPlans) {
  const int proprio = make_env(state_env())->proprio_dim();
  ActorConfig cfg = quick_actor();
  cfg.count = 2;
  cfg.seed_steps = 60;  // this actor's share: 30, one reach episode
  cfg.seed_uniform = true;
  cfg.planner.samples = 16, cfg.planner.elites = 4, cfg.planner.iterations = 1;
  cfg.plan.horizon = 2;
  auto seeding_actions = [&](bool with_model) {
    Peer peer;
    MemoryTransport t(peer.bus);
    Node node(t, "actor-1", peer.key);
    ActorService actor(node, make_env(state_env()), cfg);
    if (with_model) {
      peer.publish_policy(3, tdmpc_model_bytes(proprio));
      actor.pump(0);
      EXPECT_EQ(actor.policy_version(), 3);
    }
    actor.run_episode(false);  // no policy needed: nothing waits
    EXPECT_EQ(actor.counters().env_steps, 30);
    EXPECT_EQ(actor.counters().planned_steps, 0);
    if (with_model) {
      actor.run_episode(false);
      EXPECT_EQ(actor.counters().planned_steps, 30);
    }
    peer.node.spin_once(0);
    std::vector<float> out;
    for (auto& r : peer.records)
      if (r.step > 0 && r.step <= 30 && r.episode_id == peer.records.front().episode_id)
        out.insert(out.end(), r.action.begin(), r.action.end());
    return out;
  };
  const std::vector<float> without = seeding_actions(false), with = seeding_actions(true);
  ASSERT_EQ(without.size(), 30u * 7u);
  EXPECT_EQ(with, without);
  float lo = 1, hi = -1;
  for (float x : without) {
    EXPECT_LE(std::abs(x), 1.f);
    lo = std::min(lo, x), hi = std::max(hi, x);
  }
  // 210 uniform draws: all inside +-0.9 with chance 0.9^210 < 1e-9.
  EXPECT_LT(lo, -0.9f);
  EXPECT_GT(hi, 0.9f);
}

// MoDem's phase-2 block (learner.seed_updates > 0): past its seeding share an actor takes no
// planned step until it holds the model the block produced (the learner's plan_from_version);
// the first planned episode is that version's.
TEST(ActorService, AfterSeedingPlansOnlyWithTheBlocksModel) {
  const int proprio = make_env(state_env())->proprio_dim();
  ActorConfig cfg = quick_actor();
  cfg.count = 2;
  cfg.seed_steps = 60;  // this actor's share: 30, one reach episode
  cfg.seed_updates = 200;
  cfg.planner.samples = 16, cfg.planner.elites = 4, cfg.planner.iterations = 1;
  cfg.plan.horizon = 2;
  {  // past its share, holding the seeding model v3 while the block's is v4: no planned step
    ActorConfig c = cfg;
    c.start_steps = 30;
    Peer peer;
    MemoryTransport t(peer.bus);
    Node node(t, "actor-1", peer.key);
    ActorService actor(node, make_env(state_env()), c);
    peer.publish_policy(3, tdmpc_model_bytes(proprio));
    publish_stats(peer.node, "learner", {{"updates", 200}, {"pace_updates", 60}, {"plan_from_version", 4}});
    actor.pump(0);
    publish_control(peer.node, "shutdown", "actor");
    actor.run_episode(false);
    EXPECT_EQ(actor.counters().env_steps, 30);
    EXPECT_EQ(actor.counters().planned_steps, 0);
  }
  Peer peer;
  MemoryTransport t(peer.bus);
  Node node(t, "actor-1", peer.key);
  ActorService actor(node, make_env(state_env()), cfg);
  peer.publish_policy(3, tdmpc_model_bytes(proprio));
  actor.pump(0);
  actor.run_episode(false);  // seeding: pi(z) + noise with v3
  EXPECT_EQ(actor.counters().env_steps, 30);
  EXPECT_EQ(actor.counters().planned_steps, 0);
  peer.publish_policy(4, tdmpc_model_bytes(proprio));
  publish_stats(peer.node, "learner", {{"updates", 200}, {"pace_updates", 60}, {"plan_from_version", 4}});
  actor.pump(0);
  actor.run_episode(false);
  EXPECT_EQ(actor.counters().planned_steps, 30);
  peer.node.spin_once(0);
  ASSERT_EQ(peer.episodes.size(), 2u);
  EXPECT_EQ(peer.episodes[0].policy_version, 3);
  EXPECT_EQ(peer.episodes[1].policy_version, 4);  // the first planned episode: the block's model
}

// The pace, by hand. Learner: (learning_starts 100 + 300 updates / utd 0.5) / 2 actors + lead 20
// = 370. Embedder: the pace it announces, 1,500 run steps, / 2 actors = 750, no lead (its model
// serves at exactly that step). Both: the lower. Neither: no limit.
TEST(ActorService, StepLimitPacesToTheLearnerOrTheEmbedder) {
  ActorConfig c;
  c.count = 2, c.max_lead_steps = 20, c.utd = 0.5, c.warmup_steps = 100, c.embed_every = 300;
  c.sync_with_learner = true, c.serve_lag = -1;
  EXPECT_DOUBLE_EQ(actor_step_limit(c, 300, 1500), 370.0);
  c.sync_with_learner = false, c.serve_lag = 1;
  EXPECT_DOUBLE_EQ(actor_step_limit(c, 300, 1500), 750.0);
  EXPECT_DOUBLE_EQ(actor_step_limit(c, 300, 601), 300.5);  // an odd pace: the two shares reach 602 >= 601
  c.sync_with_learner = true;
  EXPECT_DOUBLE_EQ(actor_step_limit(c, 300, 1500), 370.0);
  EXPECT_DOUBLE_EQ(actor_step_limit(c, 2000, 600), 300.0);
  c.sync_with_learner = false, c.serve_lag = -1;
  EXPECT_TRUE(std::isinf(actor_step_limit(c, 300, 1500)));
  c.sync_with_learner = true, c.utd = 0;  // utd 0: the learner runs unpaced
  EXPECT_TRUE(std::isinf(actor_step_limit(c, 300, 1500)));
}

// The embedder's keys the actor borrows: its pace and the one ONNX file a planner may name.
TEST(ActorConfig, BorrowsTheEmbeddersPaceAndOnnxFile) {
  Config cfg;
  ActorConfig c;
  register_actor_config(cfg, &c);
  cfg.set_all({"embedder.serve_lag=0.5", "embedder.embed_every=200", "embedder.onnx_model=/m/dino.onnx"});
  EXPECT_DOUBLE_EQ(c.serve_lag, 0.5);
  EXPECT_EQ(c.embed_every, 200);
  EXPECT_EQ(c.onnx_model, "/m/dino.onnx");
}

// The planner's keys: the discount is the learner's learner.gamma (one key), the schedules are
// planner.*_from / *_steps, and the planner is built with min_std as its proposals' fixed noise.
TEST(ActorConfig, PlannerDiscountIsLearnerGammaAndSchedulesAreKeys) {
  Config cfg;
  ActorConfig c;
  register_actor_config(cfg, &c);
  EXPECT_FLOAT_EQ(c.planner.discount, 0.99f);
  cfg.set_all({"learner.gamma=0.9", "planner.horizon=4", "planner.horizon_from=2", "planner.horizon_steps=100",
               "planner.min_std=0.05", "planner.min_std_from=0.2", "planner.min_std_steps=50"});
  EXPECT_FLOAT_EQ(c.planner.discount, 0.9f);
  EXPECT_EQ(c.plan_schedule.horizon_from, 2);
  EXPECT_EQ(c.plan_schedule.horizon_steps, 100);
  EXPECT_FLOAT_EQ(c.plan_schedule.min_std_from, 0.2f);
  EXPECT_EQ(c.plan_schedule.min_std_steps, 50);
  const MppiOptions m = planner_options(c.planner, c.plan);
  EXPECT_EQ(m.horizon, 4);
  EXPECT_FLOAT_EQ(m.policy_std, 0.05f);
  EXPECT_FLOAT_EQ(m.discount, 0.9f);
}

// The actor plans each episode with the schedules' values at the run step the episode starts:
// actor 1 of 2 at its step 3,125 = run step 6,250 under MoDem's schedules: horizon
// int(1 + 4 x 6250 / 25000) = 2, floor 0.1 - 0.05 x 6250 / 12500 = 0.075; the planner discounts
// with learner.gamma.
TEST(ActorService, PlansWithTheSchedulesAtTheRunStepAndTheLearnersGamma) {
  auto env0 = make_env(state_env());
  const int proprio = env0->proprio_dim();
  ActorConfig cfg = quick_actor();
  cfg.count = 2;
  cfg.start_steps = 3125;
  cfg.max_steps = 0;
  cfg.planner.samples = 16, cfg.planner.elites = 4, cfg.planner.iterations = 1;
  cfg.planner.discount = 0.9f;
  cfg.plan.horizon = 5, cfg.plan.min_std = 0.05f;
  cfg.plan_schedule = {1, 25000, 0.1f, 12500};
  Peer peer;
  MemoryTransport t(peer.bus);
  Node node(t, "actor-1", peer.key);
  ActorService actor(node, std::move(env0), cfg);
  peer.publish_policy(1, tdmpc_model_bytes(proprio));
  actor.pump(0);
  ASSERT_NE(actor.model(), nullptr);
  actor.run_episode(false);
  EXPECT_EQ(actor.episode_plan().horizon, 2);
  EXPECT_FLOAT_EQ(actor.episode_plan().min_std, 0.075f);
  EXPECT_EQ(actor.model()->planner().mean().cols(), 2);  // the last plan's horizon
  EXPECT_FLOAT_EQ(actor.model()->planner().options().discount, 0.9f);
  EXPECT_FLOAT_EQ(actor.model()->planner().options().policy_std, 0.05f);
  EXPECT_EQ(actor.model()->planner().options().horizon, 5);
}

// The embedder's E2C planner (LNE2, embedder/e2c.h) on `state` features of state_dim values.
std::vector<uint8_t> e2c_model_bytes(int state_dim) {
  embedder::ModelSpec m;
  m.feature_dim = state_dim, m.latent_dim = 4, m.action_dim = 7, m.hidden = {16};
  embedder::FeatureSpec f;
  f.kind = "state", f.state_dim = state_dim, f.cameras = 0;
  std::mt19937 rng(4);
  embedder::EmbedModel<float> model(m, rng);
  return embedder::encode_e2c_model(model, f, nn::Matf::Constant(4, 1, 0.5f));
}

// E2C at the actor: with no policy it acts at random; an LNE2 planner that fits the env is
// accepted and every step is planned toward its goal latent; one reading other state dims or
// with damaged bytes is refused; a SAC policy replaces it.
TEST(ActorService, PlansWithTheEmbeddersE2cModel) {
  const int proprio = make_env(state_env())->proprio_dim();
  ActorConfig cfg = quick_actor();
  cfg.planner.samples = 16, cfg.planner.elites = 4, cfg.planner.iterations = 2;
  cfg.plan.horizon = 2;
  Peer peer;
  MemoryTransport t(peer.bus);
  Node node(t, "actor-1", peer.key);
  ActorService actor(node, make_env(state_env()), cfg);
  actor.run_episode(false);  // no policy, no seeding: uniform random actions
  EXPECT_EQ(actor.counters().env_steps, 30);
  EXPECT_EQ(actor.counters().planned_steps, 0);
  peer.publish_policy(1, e2c_model_bytes(proprio + 1));  // reads one state value too many: refused
  actor.pump(0);
  auto damaged = e2c_model_bytes(proprio);
  damaged.resize(damaged.size() - 3);
  peer.publish_policy(2, damaged);
  actor.pump(0);
  EXPECT_EQ(actor.policy_version(), -1);
  EXPECT_EQ(actor.counters().policies_refused, 2);
  peer.publish_policy(3, e2c_model_bytes(proprio));
  actor.pump(0);
  EXPECT_EQ(actor.policy_version(), 3);
  actor.run_episode(false);
  EXPECT_EQ(actor.counters().env_steps, 60);
  EXPECT_EQ(actor.counters().planned_steps, 30);
  peer.node.spin_once(0);
  for (auto& r : peer.records)
    for (float a : r.action) EXPECT_LE(std::abs(a), 1.f);
  peer.publish_policy(4, policy_bytes(proprio));  // a SAC policy replaces the planner
  actor.pump(0);
  EXPECT_EQ(actor.policy_version(), 4);
  actor.run_episode(false);
  EXPECT_EQ(actor.counters().planned_steps, 30);
}

TEST(ActorService, EvaluateRunsDeterministicEpisodesWithoutTransitions) {
  Peer peer;
  MemoryTransport t(peer.bus);
  Node node(t, "actor-1", peer.key);
  ActorConfig cfg = quick_actor();
  cfg.eval_episodes = 2;
  cfg.max_steps = 1;  // one training episode's first step, then stop
  auto env = make_env(state_env());
  const int proprio = env->proprio_dim();
  ActorService actor(node, std::move(env), cfg);
  auto good = policy_bytes(proprio);
  peer.publish_policy(1, good);
  publish_control(peer.node, "evaluate", "actor");
  actor.pump(0);
  actor.run();
  peer.node.spin_once(0);
  int evals = 0;
  for (auto& e : peer.episodes) evals += e.eval;
  EXPECT_EQ(evals, 2);
  EXPECT_EQ(actor.counters().eval_episodes, 2);
  for (auto& r : peer.records) EXPECT_EQ(r.policy_version, 1);
  // The two eval episodes used the same deterministic policy on distinct seeds: no records.
  EXPECT_LE(peer.records.size(), static_cast<size_t>(actor.counters().env_steps + actor.counters().episodes + 1));
}

// The first evaluation round writes a video of its first episode (H.264 in an MP4: the 'avc1'
// sample entry; the index, 'moov', before the media data, 'mdat', so a browser plays it while it
// loads), later rounds only once eval_video_every env steps have passed.
TEST(ActorService, EvaluationVideoIsH264AndPeriodic) {
  Peer peer;
  MemoryTransport t(peer.bus);
  Node node(t, "actor-1", peer.key);
  ActorConfig cfg = quick_actor();
  cfg.eval_episodes = 1;
  // Rounds run between episodes (reach: 30 steps): at 0 (requested), 30 and 60 env steps.
  cfg.eval_every = 30;
  cfg.max_steps = 90;
  cfg.eval_video_every = 60;  // videos at 0 and 60
  const std::string dir = ::testing::TempDir() + "/lane_eval_videos_" + std::to_string(getpid());
  std::filesystem::remove_all(dir);
  cfg.video_dir = dir;
  EnvConfig e = state_env();
  e.render = true;
  e.image_size = 32;
  auto env = make_env(e);
  const int proprio = env->proprio_dim();
  ActorService actor(node, std::move(env), cfg);
  peer.publish_policy(1, policy_bytes(proprio, 7, 2, 32));
  publish_control(peer.node, "evaluate", "actor");
  actor.pump(0);
  actor.run();
  ASSERT_EQ(actor.counters().eval_episodes, 3);
  std::vector<std::string> files;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) files.push_back(entry.path().filename());
  std::sort(files.begin(), files.end());
  const std::string id = std::to_string(cfg.id);
  ASSERT_EQ(files, (std::vector<std::string>{"eval_actor" + id + "_step0.mp4", "eval_actor" + id + "_step60.mp4"}));
  std::ifstream f(dir + "/" + files[0], std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  EXPECT_NE(bytes.find("avc1"), std::string::npos) << "not H.264";
  std::vector<std::string> top;  // the file's top-level boxes: 32-bit big-endian size, then type
  for (size_t at = 0; at + 8 <= bytes.size();) {
    uint64_t size = 0;
    for (int i = 0; i < 4; ++i) size = size << 8 | uint8_t(bytes[at + size_t(i)]);
    top.push_back(bytes.substr(at + 4, 4));
    if (size == 1 && at + 16 <= bytes.size()) {  // a 64-bit size follows the type
      size = 0;
      for (int i = 8; i < 16; ++i) size = size << 8 | uint8_t(bytes[at + size_t(i)]);
    }
    if (size < 8) break;
    at += size;
  }
  const auto moov = std::find(top.begin(), top.end(), "moov"), mdat = std::find(top.begin(), top.end(), "mdat");
  ASSERT_NE(moov, top.end());
  ASSERT_NE(mdat, top.end());
  EXPECT_LT(moov - top.begin(), mdat - top.begin()) << "moov after mdat: not fast start";
  std::filesystem::remove_all(dir);
}

// A policy stored in a run database runs on the env as lane-env --policy learned does: the
// newest or a given version, deterministic actions equal to the Policy's own tanh(mu); a missing
// file, a database without policies and a policy of the wrong shape are one-line errors.
TEST(LearnedPolicy, RunsAStoredPolicyAndRefusesWhatDoesNotFit) {
  const std::string path = ::testing::TempDir() + "/learned_policy_test.db";
  std::remove(path.c_str());
  auto env = make_env(state_env());
  const int proprio = env->proprio_dim();
  {
    Db db(path);
    EXPECT_THROW(LearnedPolicy::from_db(path, -1, *env, true), std::runtime_error);  // no table yet
    save_policy(db, {3, 1, 30, 60, policy_bytes(proprio)}, 5);
    save_policy(db, {4, 2, 40, 80, policy_bytes(proprio + 3)}, 5);
  }
  try {
    LearnedPolicy::from_db(path, -1, *env, true);  // newest = v4, wrong proprio size
    ADD_FAILURE() << "v4 does not fit the env";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("proprio"), std::string::npos) << e.what();
  }
  EXPECT_THROW(LearnedPolicy::from_db(path + ".missing", -1, *env, true), std::runtime_error);
  EXPECT_THROW(LearnedPolicy::from_db(path, 7, *env, true), std::runtime_error);
  auto lp = LearnedPolicy::from_db(path, 3, *env, true);
  EXPECT_EQ(lp->version(), 3);
  EXPECT_EQ(lp->env_steps, 60);
  Policy ref = Policy::from_bytes(policy_bytes(proprio));
  std::mt19937 rng(0);
  Observation obs = env->reset(1);
  lp->reset(1);
  for (int k = 0; k < 5; ++k) {
    const Action a = lp->act(*env, obs);
    const std::vector<float> want = ref.act(nullptr, obs.proprio.data(), true, rng);
    for (int i = 0; i < 7; ++i) EXPECT_FLOAT_EQ(a[size_t(i)], want[size_t(i)]);
    obs = env->step(a).obs;
  }
}

// A stored planner in the run database at `path` (version `good` fits the env, `bad` reads other
// proprio) is planned with, as the run's actors did: planner.* applied, the same reset seed gives
// the same plan, actions in [-1, 1]; the one that does not fit is refused with one line.
void expect_stored_planner_runs(const std::string& path, int64_t good, int64_t bad) {
  auto env = make_env(state_env());
  try {
    LearnedPolicy::from_db(path, bad, *env, true);
    ADD_FAILURE() << "v" << bad << " does not fit the env";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("values, the env gives"), std::string::npos) << e.what();
  }
  MppiOptions planner;
  planner.samples = 16, planner.elites = 4, planner.iterations = 2;
  PlanOptions plan;
  plan.horizon = 2;
  auto a1 = LearnedPolicy::from_db(path, good, *env, true, planner, plan);
  auto a2 = LearnedPolicy::from_db(path, good, *env, true, planner, plan);
  EXPECT_EQ(a1->version(), good);
  Observation obs = env->reset(2);
  a1->reset(9), a2->reset(9);
  for (int k = 0; k < 4; ++k) {
    const Action x = a1->act(*env, obs), y = a2->act(*env, obs);
    for (int i = 0; i < 7; ++i) {
      EXPECT_EQ(x[size_t(i)], y[size_t(i)]);
      EXPECT_LE(std::abs(x[size_t(i)]), 1.f);
    }
    obs = env->step(x).obs;
  }
}

// A modem run's TD-MPC model, stored by the learner.
TEST(LearnedPolicy, PlansWithAStoredTdmpcModel) {
  const std::string path = ::testing::TempDir() + "/learned_tdmpc_test.db";
  std::remove(path.c_str());
  const int proprio = make_env(state_env())->proprio_dim();
  {
    Db db(path);
    save_policy(db, {5, 1, 30, 60, tdmpc_model_bytes(proprio)}, 5);
    save_policy(db, {6, 2, 40, 80, tdmpc_model_bytes(proprio + 2)}, 5);
  }
  expect_stored_planner_runs(path, 5, 6);
}

// An e2c run's planner, stored by the embedder with its checkpoints (lane watch runs it).
TEST(LearnedPolicy, PlansWithAStoredE2cPlanner) {
  const std::string path = ::testing::TempDir() + "/learned_e2c_test.db";
  std::remove(path.c_str());
  const int proprio = make_env(state_env())->proprio_dim();
  {
    embedder::CheckpointStore store(path);
    store.save_planner({2, 1, 30, 60, e2c_model_bytes(proprio)}, 3);
    store.save_planner({3, 2, 40, 80, e2c_model_bytes(proprio + 1)}, 3);
  }
  expect_stored_planner_runs(path, 2, 3);
}

ack_t ack_of(int32_t actor, int64_t epoch, int64_t seq) {
  ack_t a;
  a.n = 1;
  a.actor_id = {actor};
  a.actor_epoch = {epoch};
  a.acked_seq = {seq};
  return a;
}

TEST(ActorClaim, EpochIsTheReplaysNewestPlusOne) {
  Peer peer;
  MemoryTransport t(peer.bus);
  Node node(t, "actor-1", peer.key);
  int calls = 0;
  auto publish_once = [&](auto&& send) {
    return [&, send] {
      if (calls++ == 1) send();
      return false;
    };
  };
  ack_t other = ack_of(0, 9, 10);
  other.n = 2;
  other.actor_id.push_back(1);
  other.actor_epoch.push_back(6);
  other.acked_seq.push_back(2);
  EXPECT_EQ(claim_actor_id(node, 1, 0.05, 5, publish_once([&] { peer.node.publish(channel::kAck, other); })), 7);
  calls = 0;
  ack_t none;
  none.n = 0;  // a fresh run: the replay knows no actor yet
  EXPECT_EQ(claim_actor_id(node, 1, 0.05, 5, publish_once([&] { peer.node.publish(channel::kAck, none); })), 1);
  // A run from before epochs were counters holds wall-clock epochs (us): the next one still works.
  calls = 0;
  ack_t old = ack_of(1, 1797416731961356, 40);
  const int64_t e = claim_actor_id(node, 1, 0.05, 5, publish_once([&] { peer.node.publish(channel::kAck, old); }));
  EXPECT_EQ(e, 1797416731961357);
  ActorConfig cfg = quick_actor();
  cfg.epoch = e;
  ActorService actor(node, make_env(state_env()), cfg);
  actor.run_episode(false);
  EXPECT_EQ(actor.outbox().options().actor_epoch, e);
  // No replay: a clear error after wait_s.
  try {
    claim_actor_id(node, 1, 0.05, 0.2, [] { return false; });
    ADD_FAILURE() << "claimed without a replay";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("no LANE_ACK"), std::string::npos) << e.what();
  }
}

TEST(ActorClaim, ALiveActorWithTheIdRefusesTheNewOne) {
  Peer peer;
  MemoryTransport t(peer.bus), t_old(peer.bus);
  Node node(t, "actor-1", peer.key), old(t_old, "actor-1", peer.key);  // the running one: another epoch
  int calls = 0;
  auto live = [&] {
    if (calls++ == 1) {
      heartbeat_t h;
      h.role = "actor";
      h.pid = 4242;
      h.state = "running";
      h.uptime_s = 100;
      old.publish(channel::kHeartbeat, h);
      {
        ack_t a = ack_of(1, 3, 10);
        peer.node.publish(channel::kAck, a);
      }
    }
    return false;
  };
  try {
    claim_actor_id(node, 1, 0.1, 5, live);
    ADD_FAILURE() << "claimed a live id";
  } catch (const ActorIdInUse& e) {
    EXPECT_NE(std::string(e.what()).find("pid 4242"), std::string::npos) << e.what();
  }
  // Its own heartbeats (same epoch) do not count.
  calls = 0;
  auto own = [&] {
    if (calls++ == 1) {
      heartbeat_t h;
      h.uptime_s = 100;
      node.publish(channel::kHeartbeat, h);
      {
        ack_t a = ack_of(1, 3, 10);
        peer.node.publish(channel::kAck, a);
      }
    }
    return false;
  };
  EXPECT_EQ(claim_actor_id(node, 1, 0.1, 5, own), 4);
}

TEST(ActorClaim, ADeadTwinsCapturedHeartbeatsDoNotStopItsReplacement) {
  Peer peer;
  MemoryTransport t(peer.bus), t_dead(peer.bus), t_spy(peer.bus);
  std::vector<uint8_t> captured;
  t_spy.subscribe(channel::kHeartbeat, [&](const std::string&, const uint8_t* d, size_t n) { captured.assign(d, d + n); },
                  10);
  {
    Node dead(t_dead, "actor-1", peer.key);  // its last heartbeat, recorded by a hostile peer
    heartbeat_t h;
    h.uptime_s = 100;
    dead.publish(channel::kHeartbeat, h);
    t_spy.handle(0);
  }
  ASSERT_FALSE(captured.empty());
  std::this_thread::sleep_for(std::chrono::milliseconds(int(kClaimSkewS * 1000) + 200));
  Node node(t, "actor-1", peer.key);  // the replacement, within security.max_clock_skew_s of it
  int calls = 0;
  auto replayed = [&] {
    if (calls++ == 1) {
      t_spy.publish(channel::kHeartbeat, captured.data(), captured.size());
      ack_t a = ack_of(1, 3, 10);
      peer.node.publish(channel::kAck, a);
    }
    return false;
  };
  EXPECT_EQ(claim_actor_id(node, 1, 0.1, 5, replayed), 4);
}

TEST(ActorService, StopsWhenAnOlderTwinOrANewerEpochHasTheId) {
  Peer peer;
  MemoryTransport t(peer.bus), t_twin(peer.bus);
  Node node(t, "actor-1", peer.key), twin(t_twin, "actor-1", peer.key);
  ActorConfig cfg = quick_actor();
  cfg.epoch = 5;
  ActorService actor(node, make_env(state_env()), cfg);
  heartbeat_t young;
  young.uptime_s = 0;  // started after this one: it is the one to stop, not this
  twin.publish(channel::kHeartbeat, young);
  EXPECT_NO_THROW(actor.pump(0));
  heartbeat_t h;
  h.uptime_s = 1000;
  twin.publish(channel::kHeartbeat, h);
  EXPECT_THROW(actor.pump(0), ActorIdInUse);
  ack_t own_epoch = ack_of(1, 5, -1), newer = ack_of(1, 6, -1);
  peer.node.publish(channel::kAck, own_epoch);  // its own epoch: fine
  EXPECT_NO_THROW(actor.pump(0));
  peer.node.publish(channel::kAck, newer);  // a newer process of id 1 took over
  try {
    actor.pump(0);
    ADD_FAILURE() << "kept running after a newer epoch took the id";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("taken over"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace lane
