// Evaluation rounds on hand-made episode streams: a run round closes only when every actor has
// closed its own, late actors join the next round, flush() ends the open ones; and lane-monitor
// writes each round's mean to TensorBoard at the round's step (a real event file, read back).
#include <gtest/gtest.h>

#include <filesystem>
#include <memory>
#include <string>

#include "core/bus/channels.h"
#include "core/bus/node.h"
#include "core/bus/transport.h"
#include "tools/eval_rounds.h"
#include "tools/run_monitor.h"

namespace lane {
namespace {

TEST(EvalRounds, ARunRoundClosesWhenEveryActorClosedItsOwn) {
  EvalRounds r;
  // Actor 0's first round at its step 1000: success (return 10), failure (return -30).
  EXPECT_TRUE(r.add(0, 1000, true, true, 10, 2000).empty());
  EXPECT_TRUE(r.add(0, 1000, true, false, -30, 2000).empty());
  // Actor 1's first round at its step 990: two successes (returns 20, 40), recorded at 1990 first.
  EXPECT_TRUE(r.add(1, 990, true, true, 20, 1990).empty());
  EXPECT_TRUE(r.add(1, 990, true, true, 40, 2010).empty());
  EXPECT_TRUE(r.add(0, 1001, false, false, -50, 2020).empty());  // actor 0 trains again: its round closed
  const auto done = r.add(1, 991, false, true, 5, 2030);          // actor 1 too: the run's round 1
  ASSERT_EQ(done.size(), 1u);
  EXPECT_EQ(done[0].index, 1);
  EXPECT_EQ(done[0].episodes, 4);
  EXPECT_DOUBLE_EQ(done[0].success_rate, 0.75);            // 3 of 4
  EXPECT_DOUBLE_EQ(done[0].return_mean, (10 - 30 + 20 + 40) / 4.0);  // 10
  EXPECT_EQ(done[0].step, 1990);                           // its first episode's run step
}

TEST(EvalRounds, AnEvaluationAtAnotherStepClosesTheActorsRound) {
  EvalRounds r;
  EXPECT_TRUE(r.add(0, 1000, true, true, 1, 1000).empty());
  const auto done = r.add(0, 2000, true, false, 3, 2000);  // round 2 starts: round 1 is done
  ASSERT_EQ(done.size(), 1u);
  EXPECT_DOUBLE_EQ(done[0].success_rate, 1.0);
  const auto rest = r.flush();                              // the run ends: round 2 as it stands
  ASSERT_EQ(rest.size(), 1u);
  EXPECT_EQ(rest[0].index, 2);
  EXPECT_DOUBLE_EQ(rest[0].success_rate, 0.0);
  EXPECT_DOUBLE_EQ(rest[0].return_mean, 3.0);
  EXPECT_TRUE(r.flush().empty());
}

TEST(EvalRounds, AnActorThatJoinsLateJoinsTheNextRound) {
  EvalRounds r;
  r.add(0, 1000, true, true, 0, 1000);
  ASSERT_EQ(r.add(0, 1001, false, false, 0, 1001).size(), 1u);  // round 1: actor 0 alone
  r.add(7, 500, true, false, 0, 1500);                           // actor 7 appears: round 2
  r.add(0, 2000, true, true, 0, 2000);
  r.add(0, 2001, false, false, 0, 2001);
  const auto done = r.add(7, 501, false, false, 0, 2002);
  ASSERT_EQ(done.size(), 1u);
  EXPECT_EQ(done[0].index, 2);
  EXPECT_EQ(done[0].episodes, 2);
  EXPECT_DOUBLE_EQ(done[0].success_rate, 0.5);
  EXPECT_EQ(done[0].step, 1500);
}

episode_t episode(int32_t actor, int64_t id, int64_t actor_steps, bool eval, bool success, float ret) {
  episode_t e{};
  e.actor_id = actor, e.episode_id = id, e.task = "reach", e.length = 10, e.success = success;
  e.eval = eval, e.episode_return = ret, e.env_steps = actor_steps;
  return e;
}

TEST(RunMonitor, WritesEachEvaluationRoundsMeanToTensorBoard) {
  const std::string dir = ::testing::TempDir() + "/eval_rounds_test_run";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport tm(bus), ta(bus);
  Node monitor_node(tm, "monitor"), actor(ta, "actor-0");
  std::string events;
  {
    RunMonitor monitor(monitor_node, dir + "/lane.db");
    auto send = [&](episode_t e) {
      actor.publish(channel::kEpisode, e);
      monitor_node.spin_once(0);
    };
    send(episode(0, 1, 100, true, true, 50));
    send(episode(0, 2, 100, true, false, -10));
    send(episode(0, 3, 100, true, true, 30));
    send(episode(0, 4, 101, false, false, -30));  // round 1 done: 2/3, mean return 70/3
    send(episode(0, 5, 300, true, true, 80));     // round 2, left open: written at the monitor's end
  }
  for (const auto& f : std::filesystem::directory_iterator(dir + "/tb")) events = f.path().string();
  std::vector<TbScalar> rate, ret;
  for (const auto& s : read_tb_scalars(events)) {
    if (s.tag == "eval/success_rate") rate.push_back(s);
    if (s.tag == "eval/return_mean") ret.push_back(s);
  }
  ASSERT_EQ(rate.size(), 2u);
  ASSERT_EQ(ret.size(), 2u);
  EXPECT_NEAR(rate[0].value, 2.0 / 3.0, 1e-6);
  EXPECT_NEAR(ret[0].value, 70.0 / 3.0, 1e-5);
  EXPECT_EQ(rate[0].step, 100);  // the run step of the round's first episode (no stored count yet)
  EXPECT_NEAR(rate[1].value, 1.0, 1e-6);
  EXPECT_NEAR(ret[1].value, 80.0, 1e-5);
}

}  // namespace
}  // namespace lane
