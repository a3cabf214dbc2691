// lane-actor's loop in one process over the in-memory bus, with the real reach task (state only,
// no rendering): every step goes out with contiguous record_seq and is resent until acked;
// policies with a bad MAC, bad bytes or wrong shapes are refused and the last good one kept;
// "evaluate" runs deterministic episodes that publish no transitions.
#include <gtest/gtest.h>

#include <unistd.h>

#include <cstdio>
#include <fstream>
#include <map>

#include "actor/actor_service.h"
#include "actor/learned_policy.h"
#include "core/channels.h"
#include "core/chunking.h"
#include "core/control.h"
#include "core/policy_store.h"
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
  Node node{t, "peer"};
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
  void publish_policy(int64_t version, const std::vector<uint8_t>& bytes, const std::vector<uint8_t>& mac) {
    auto ranges = chunk_ranges(bytes.size(), 1000);
    for (size_t i = 0; i < ranges.size(); ++i) {
      policy_chunk_t c;
      c.version = version;
      c.payload_id = version;
      c.index = static_cast<int32_t>(i);
      c.count = static_cast<int32_t>(ranges.size());
      c.total_size = static_cast<int64_t>(bytes.size());
      c.data.assign(bytes.begin() + ranges[i].first, bytes.begin() + ranges[i].second);
      c.size = static_cast<int32_t>(c.data.size());
      c.mac = mac;
      c.mac_size = static_cast<int16_t>(mac.size());
      node.publish(channel::kPolicy, c);
    }
  }
};

std::vector<uint8_t> state_policy_bytes(int proprio_dim, int action_dim = 7) {
  PolicySpec s;
  s.n_cameras = 0;
  s.proprio_dim = proprio_dim;
  s.action_dim = action_dim;
  s.hidden = 16;
  auto actor = make_policy_actor(s);
  std::mt19937 rng(1);
  actor.init(rng);
  return encode_policy(s, actor.params());
}

TEST(ActorService, PublishesEveryStepContiguouslyAndResendsUntilAcked) {
  Peer peer;
  MemoryTransport t(peer.bus);
  Node node(t, "actor-1");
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
  Node node(t, "actor-1");
  std::string key_path = ::testing::TempDir() + "actor.key";
  MacKey key = MacKey::generate();
  { std::ofstream(key_path) << key.hex(); }
  ActorConfig cfg = quick_actor();
  cfg.key_file = key_path;
  auto env = make_env(state_env());
  const int proprio = env->proprio_dim();
  ActorService actor(node, std::move(env), cfg);

  auto good = state_policy_bytes(proprio);
  peer.publish_policy(1, good, key.sign(good.data(), good.size()));
  node.spin_once(0);
  EXPECT_EQ(actor.policy_version(), 1);

  auto good2 = state_policy_bytes(proprio);
  peer.publish_policy(2, good2, MacKey::generate().sign(good2.data(), good2.size()));  // wrong key
  node.spin_once(0);
  EXPECT_EQ(actor.policy_version(), 1);

  auto wrong_shape = state_policy_bytes(proprio + 3);
  peer.publish_policy(3, wrong_shape, key.sign(wrong_shape.data(), wrong_shape.size()));
  node.spin_once(0);
  EXPECT_EQ(actor.policy_version(), 1);

  std::vector<uint8_t> junk(300, 7);
  peer.publish_policy(4, junk, key.sign(junk.data(), junk.size()));
  node.spin_once(0);
  EXPECT_EQ(actor.policy_version(), 1);
  EXPECT_EQ(actor.counters().policies_refused, 3);

  peer.publish_policy(5, good2, key.sign(good2.data(), good2.size()));
  node.spin_once(0);
  EXPECT_EQ(actor.policy_version(), 5);
  EXPECT_EQ(actor.counters().policies_accepted, 2);
}

TEST(ActorService, EvaluateRunsDeterministicEpisodesWithoutTransitions) {
  Peer peer;
  MemoryTransport t(peer.bus);
  Node node(t, "actor-1");
  ActorConfig cfg = quick_actor();
  cfg.eval_episodes = 2;
  cfg.max_steps = 1;  // one training episode's first step, then stop
  auto env = make_env(state_env());
  const int proprio = env->proprio_dim();
  ActorService actor(node, std::move(env), cfg);
  auto good = state_policy_bytes(proprio);
  peer.publish_policy(1, good, {});
  publish_control(peer.node, "evaluate", "actor", std::nullopt);
  node.spin_once(0);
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
    save_policy(db, {3, 1, 30, 60, state_policy_bytes(proprio)}, 5);
    save_policy(db, {4, 2, 40, 80, state_policy_bytes(proprio + 3)}, 5);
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
  Policy ref = Policy::from_bytes(state_policy_bytes(proprio));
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

}  // namespace
}  // namespace lane
