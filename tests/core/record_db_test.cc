#include <gtest/gtest.h>

#include <filesystem>

#include "core/record_db.h"
#include "tests/core/lcm_samples.h"

namespace lane {
namespace {

std::string fresh(const std::string& name) {
  std::string p = ::testing::TempDir() + name;
  for (const char* s : {"", "-wal", "-shm"}) std::filesystem::remove(p + s);
  return p;
}

TEST(RecordDb, InsertDedupReadBack) {
  std::string path = fresh("records.db");
  {
    RecordDb db(path);
    transition_t t = testing::sample_transition();
    int64_t id = db.insert(t);
    EXPECT_GT(id, 0);
    EXPECT_EQ(db.insert(t), -1);  // same (actor_id, episode_id, step)
    t.step = 6;
    t.is_demo = false;
    EXPECT_GT(db.insert(t), id);
    EXPECT_EQ(db.count(), 2);
    EXPECT_EQ(db.count(true), 1);
  }
  RecordDb db(path);  // reopened: same contents
  EXPECT_EQ(db.count(), 2);
  auto id = db.find(3, 7, 5);
  ASSERT_TRUE(id.has_value());
  auto r = db.get(*id);
  ASSERT_TRUE(r.has_value());
  transition_t want = testing::sample_transition();
  EXPECT_EQ(r->images, want.images);
  EXPECT_EQ(r->action, want.action);
  EXPECT_EQ(r->proprio, want.proprio);
  EXPECT_EQ(r->task, "lift");
  EXPECT_TRUE(r->is_demo);
  EXPECT_TRUE(r->truncated);
  EXPECT_EQ(r->record_seq, 42);
  std::vector<int> steps;
  db.for_each([&](int64_t, const transition_t& x) {
    steps.push_back(x.step);
    return true;
  });
  EXPECT_EQ(steps, (std::vector<int>{5, 6}));
  EXPECT_FALSE(db.find(3, 7, 99).has_value());
}

TEST(RecordDb, RolledBackTransactionLeavesNothing) {
  std::string path = fresh("rollback.db");
  RecordDb db(path);
  {
    Transaction tx(db.db());
    db.insert(testing::sample_transition());
  }
  EXPECT_EQ(db.count(), 0);
}

TEST(RecordDb, RefusesNewerSchema) {
  std::string path = fresh("newer.db");
  { RecordDb db(path); db.db().exec("UPDATE schema_versions SET version=99 WHERE component='records'"); }
  EXPECT_THROW(RecordDb db(path), StorageError);
}

TEST(RecordDb, MissingDirectoryIsAClearError) {
  try {
    RecordDb db("/nonexistent/dir/x.db");
    FAIL();
  } catch (const StorageError& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/x.db"), std::string::npos);
  }
}

}  // namespace
}  // namespace lane
