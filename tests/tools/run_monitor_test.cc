// lane-monitor's episode rows: the run step an episode is recorded at, before and after the
// replay's stored count is known (on an in-process bus and a real SQLite file).
#include <gtest/gtest.h>

#include <cstdio>
#include <memory>
#include <string>

#include "core/bus/channels.h"
#include "core/bus/node.h"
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

}  // namespace
}  // namespace lane
