// lane-monitor's episode rows: the run step an episode is recorded at, before and after the
// replay's stored count is known (on an in-process bus and a real SQLite file); the best policy
// marked from evaluation episodes; the run's config
// as a TensorBoard text summary, once over monitor restarts and again when a resume changed it.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <string>
#include <thread>

#include "core/bus/channels.h"
#include "core/bus/node.h"
#include "core/store/policy_store.h"
#include "core/store/sqlite.h"
#include "core/bus/transport.h"
#include "tools/run_monitor.h"

namespace lane {
namespace {

episode_t episode(int32_t actor, int64_t id, int64_t actor_steps) {
  episode_t e{};
  e.actor_id = actor, e.episode_id = id, e.task = "reach", e.length = 10, e.success = true;
  e.env_steps = actor_steps;
  return e;
}

int64_t run_step_of(Db& db, int32_t actor, int64_t id) {
  Stmt s = db.prepare("SELECT run_env_steps FROM episodes WHERE actor_id=? AND episode_id=?");
  s.bind(1, int64_t(actor)).bind(2, id);
  return s.step() ? s.col_int(0) : -1;
}

// Before the replay has stored a count (its meta row says 0), episodes are recorded at the sum of
// the actors' own counts: 37, then 37 + 40 = 77. Once the stored count (500) is ahead, at that.
TEST(RunMonitor, RecordsEpisodesAtTheActorsCountsUntilTheStoredCountIsAhead) {
  const std::string path = ::testing::TempDir() + "/run_monitor_test.db";
  std::remove(path.c_str());
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport tm(bus), ta0(bus), ta1(bus);
  Node monitor_node(tm, "monitor"), actor0(ta0, "actor-0"), actor1(ta1, "actor-1");
  RunMonitor monitor(monitor_node, path);
  Db db(path);
  db.exec("CREATE TABLE replay_meta(key TEXT PRIMARY KEY, value INTEGER)");
  db.exec("INSERT INTO replay_meta VALUES('online_ingested', 0)");
  monitor.poll_db();
  auto send = [&](Node& n, episode_t e) {
    n.publish(channel::kEpisode, e);
    monitor_node.spin_once(0);
  };
  send(actor1, episode(1, 1, 37));
  EXPECT_EQ(run_step_of(db, 1, 1), 37);
  send(actor0, episode(0, 1, 40));
  EXPECT_EQ(run_step_of(db, 0, 1), 77);
  EXPECT_EQ(monitor.env_steps(), 0);  // the budget still counts stored steps only
  db.exec("UPDATE replay_meta SET value=500 WHERE key='online_ingested'");
  monitor.poll_db();
  send(actor1, episode(1, 2, 80));
  EXPECT_EQ(run_step_of(db, 1, 2), 500);
}

// An evaluation episode of a stored policy version marks it best. The query that finds it is
// reset before the write: a row still held would make the write fail at once whenever the replay
// was committing (lane-monitor's "'BEGIN IMMEDIATE': database is locked" exits on stack, issue 54),
// and Transaction now refuses it every time.
TEST(RunMonitor, MarksTheBestPolicyFromEvaluationEpisodes) {
  const std::string path = ::testing::TempDir() + "/run_monitor_best.db";
  std::remove(path.c_str());
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport tm(bus), ta(bus);
  Node monitor_node(tm, "monitor"), actor(ta, "actor-0");
  RunMonitor monitor(monitor_node, path, /*eval_window=*/10, /*best_min_episodes=*/2);
  Db db(path);
  save_policy(db, PolicyRow{3, 1, 10, 100, {1, 2, 3}}, 5);
  save_policy(db, PolicyRow{4, 2, 20, 200, {4, 5, 6}}, 5);
  auto send_eval = [&](int64_t id, int64_t version, bool success) {
    episode_t e = episode(0, id, 100 * id);
    e.eval = true, e.policy_version = version, e.success = success;
    actor.publish(channel::kEpisode, e);
    monitor_node.spin_once(0);
  };
  send_eval(1, 3, true);
  EXPECT_FALSE(load_best_policy(db).has_value());  // one episode: fewer than 2
  send_eval(2, 3, true);
  send_eval(3, 4, true);
  send_eval(4, 4, false);
  std::optional<BestPolicy> best = load_best_policy(db);
  ASSERT_TRUE(best.has_value());
  EXPECT_EQ(best->policy_version, 3);  // 2/2 against version 4's 1/2
  EXPECT_DOUBLE_EQ(best->success, 1.0);
  EXPECT_EQ(best->episodes, 2);
}

// Every run/config text summary of the run's tb/ files.
std::vector<TbText> config_texts(const std::string& run_dir) {
  std::vector<TbText> out;
  for (const auto& e : std::filesystem::directory_iterator(run_dir + "/tb"))
    for (const TbText& t : read_tb_texts(e.path().string()))
      if (t.tag == "run/config") out.push_back(t);
  std::sort(out.begin(), out.end(), [](const TbText& a, const TbText& b) { return a.wall_time < b.wall_time; });
  return out;
}

TEST(RunMonitor, WritesTheRunConfigOnceAsTextAndAgainWhenAResumeChangedIt) {
  const std::string run = ::testing::TempDir() + "/run_monitor_config_run";
  std::filesystem::remove_all(run);
  std::filesystem::create_directories(run);
  std::ofstream(run + "/config.yaml") << "run:\n  seed: 0\nenv:\n  task: reach\n";
  std::ofstream(run + "/overrides.txt") << "run.seed=5\n";
  const std::string want =
      "config.yaml:\n\n    run:\n      seed: 0\n    env:\n      task: reach\n"
      "\noverrides.txt (each line a --set after config.yaml, in order):\n\n    run.seed=5\n";
  EXPECT_EQ(run_config_markdown(run), want);
  auto bus = std::make_shared<MemoryBus>();
  MemoryTransport tm(bus);
  Node node(tm, "monitor");
  { RunMonitor m(node, run + "/lane.db"); }
  std::vector<TbText> t = config_texts(run);
  ASSERT_EQ(t.size(), 1u);
  EXPECT_EQ(t[0].plugin_name, "text");
  EXPECT_EQ(t[0].dtype, 7);  // DT_STRING
  EXPECT_EQ(t[0].data_class, 2);
  EXPECT_EQ(t[0].step, 0);
  EXPECT_EQ(t[0].text, want);
  // A restarted monitor (a new event file; its name has the second and the pid): the same config
  // is not written again.
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  { RunMonitor m(node, run + "/lane.db"); }
  EXPECT_EQ(std::distance(std::filesystem::directory_iterator(run + "/tb"), {}), 2);
  EXPECT_EQ(config_texts(run).size(), 1u);
  // A resume that added an override: the new config at the run's stored step.
  std::ofstream(run + "/overrides.txt", std::ios::app) << "run.steps=900\n";
  {
    Db db(run + "/lane.db");
    db.exec("CREATE TABLE replay_meta(key TEXT PRIMARY KEY, value INTEGER)");
    db.exec("INSERT INTO replay_meta VALUES('online_ingested', 400)");
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(1100));
  { RunMonitor m(node, run + "/lane.db"); }
  t = config_texts(run);
  ASSERT_EQ(t.size(), 2u);
  EXPECT_EQ(t[1].step, 400);
  EXPECT_EQ(t[1].text, want + "    run.steps=900\n");
  // No config.yaml (a bare database): no text.
  EXPECT_EQ(run_config_markdown(run + "/tb"), "");
  std::filesystem::remove_all(run);
}

}  // namespace
}  // namespace lane
