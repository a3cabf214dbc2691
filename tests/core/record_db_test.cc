#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <thread>

#include "core/store/record_db.h"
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

// A statement that still holds a row keeps its read snapshot open, and SQLite upgrades that to a
// write without the busy timeout: while another connection writes, BEGIN IMMEDIATE fails at once.
// Transaction refuses to begin then, every time; once the statement is reset, it waits for the
// other writer and goes on.
TEST(Transaction, RefusesWhileAStatementStillReadsAndWaitsForAWriterOnceReset) {
  std::string path = fresh("snapshot.db");
  Db a(path), b(path);
  a.exec("CREATE TABLE t(x INTEGER)");
  a.exec("INSERT INTO t VALUES(1)");
  Stmt q = a.prepare("SELECT x FROM t");
  ASSERT_TRUE(q.step());
  b.exec("BEGIN IMMEDIATE");
  EXPECT_THROW(a.exec("BEGIN IMMEDIATE"), StorageError);  // SQLite's own behaviour: "database is locked"
  b.exec("COMMIT");
  EXPECT_THROW(Transaction tx(a), std::logic_error);  // no other writer now: refused all the same
  q.reset();
  b.exec("BEGIN IMMEDIATE");
  std::thread writer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    b.exec("INSERT INTO t VALUES(2)");
    b.exec("COMMIT");
  });
  {
    Transaction tx(a);  // waits for b's commit (busy timeout 10 s)
    a.exec("INSERT INTO t VALUES(3)");
    tx.commit();
  }
  writer.join();
  Stmt n = a.prepare("SELECT COUNT(*), SUM(x) FROM t");
  ASSERT_TRUE(n.step());
  EXPECT_EQ(n.col_int(0), 3);
  EXPECT_EQ(n.col_int(1), 6);
}

TEST(BlobReader, ReadsRowsByIdAndSaysWhichAreMissing) {
  std::string path = fresh("blob.db");
  Db db(path);
  db.exec("CREATE TABLE t(id INTEGER PRIMARY KEY, b BLOB, n INTEGER)");
  Stmt put = db.prepare("INSERT INTO t(id, b, n) VALUES(?, ?, 0)");
  const std::vector<uint8_t> one = {1, 2, 3}, two(30000, 7);  // two spans pages (overflow)
  put.bind(1, int64_t(1)).bind_blob(2, one.data(), one.size()).run();
  put.bind(1, int64_t(5)).bind_blob(2, two.data(), two.size()).run();
  db.exec("INSERT INTO t(id, b, n) VALUES(6, 42, 0)");  // not a blob
  ReadTransaction snap(db);
  BlobReader r(db, "t", "b");
  std::vector<uint8_t> got(3);
  ASSERT_EQ(r.seek(1), 3);
  r.read(got.data(), 3);
  EXPECT_EQ(got, one);
  EXPECT_EQ(r.seek(2), -1);  // no such row: the handle is closed, the next seek opens a new one
  EXPECT_EQ(r.seek(6), -1);  // an integer, not a blob
  ASSERT_EQ(r.seek(5), 30000);
  got.assign(30000, 0);
  r.read(got.data(), got.size());
  EXPECT_EQ(got, two);
  EXPECT_THROW(r.read(got.data(), 30001), StorageError);  // past the blob
  ASSERT_EQ(r.seek(1), 3);  // back to an earlier row
  got.assign(3, 0);
  r.read(got.data(), 3);
  EXPECT_EQ(got, one);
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
