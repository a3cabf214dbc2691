#include <gtest/gtest.h>

#include "core/config.h"

namespace lane {
namespace {

struct ReplayLike {
  int capacity = 100000;
  double demo_fraction = 0.15;
  bool prioritized = false;
  std::string mode = "uniform";
  Config cfg;
  ReplayLike() {
    cfg.add("replay.capacity", &capacity, 1, 10000000, "online tuples kept");
    cfg.add("replay.demo_fraction", &demo_fraction, 0.0, 1.0, "p_d");
    cfg.add("replay.prioritized", &prioritized, "PER");
    cfg.add("replay.mode", &mode, "sampling", {"uniform", "per"});
  }
};

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "";
}

TEST(Config, DefaultsThenFileThenOverrides) {
  ReplayLike r;
  EXPECT_EQ(r.capacity, 100000);
  r.cfg.load_string("replay:\n  capacity: 500\n  demo_fraction: 0.25\nlearner:\n  lr: 0.001\n");
  EXPECT_EQ(r.capacity, 500);
  EXPECT_DOUBLE_EQ(r.demo_fraction, 0.25);
  r.cfg.set("replay.prioritized=true");
  r.cfg.set("replay.mode=per");
  EXPECT_TRUE(r.prioritized);
  EXPECT_EQ(r.mode, "per");
  // Another service's key in --set is skipped by this binary.
  EXPECT_NO_THROW(r.cfg.set("learner.lr=0.1"));
}

// --print-config: one line per key, its value after the overrides and its help.
TEST(Config, HelpListsEveryKeyWithItsValue) {
  ReplayLike r;
  r.cfg.set("replay.capacity=500");
  EXPECT_EQ(r.cfg.help(),
            "replay.capacity: 500  # online tuples kept\n"
            "replay.demo_fraction: 0.15  # p_d\n"
            "replay.mode: uniform  # sampling\n"
            "replay.prioritized: false  # PER\n");
}

TEST(Config, UnknownKeyNamesIt) {
  ReplayLike r;
  EXPECT_EQ(error_of([&] { r.cfg.load_string("replay:\n  capacty: 5\n", "x.yaml"); }),
            "unknown key 'replay.capacty' (x.yaml)");
  EXPECT_EQ(error_of([&] { r.cfg.load_string("replya:\n  capacity: 5\n", "x.yaml"); }),
            "unknown key 'replya.capacity' (x.yaml)");
  EXPECT_EQ(error_of([&] { r.cfg.set("replay.nope=1"); }), "unknown key 'replay.nope' (--set)");
  EXPECT_EQ(error_of([&] { r.cfg.set("capacity=1"); }), "unknown key 'capacity' (--set)");
  EXPECT_EQ(error_of([&] { r.cfg.set("replay.capacity"); }),
            "--set 'replay.capacity': expected section.key=value");
}

TEST(Config, WrongTypeAndRange) {
  ReplayLike r;
  EXPECT_EQ(error_of([&] { r.cfg.set("replay.capacity=abc"); }), "replay.capacity: expected an integer, got 'abc'");
  EXPECT_EQ(error_of([&] { r.cfg.set("replay.capacity=1.5"); }), "replay.capacity: expected an integer, got '1.5'");
  EXPECT_EQ(error_of([&] { r.cfg.set("replay.capacity=0"); }), "replay.capacity = 0 is out of range [1, 10000000]");
  EXPECT_EQ(error_of([&] { r.cfg.set("replay.demo_fraction=1.5"); }),
            "replay.demo_fraction = 1.5 is out of range [0, 1]");
  EXPECT_EQ(error_of([&] { r.cfg.set("replay.demo_fraction=nan"); }),
            "replay.demo_fraction: expected a number, got 'nan'");
  EXPECT_EQ(error_of([&] { r.cfg.set("replay.demo_fraction=.nan"); }),
            "replay.demo_fraction = .nan is out of range [0, 1]");
  EXPECT_EQ(error_of([&] { r.cfg.set("replay.prioritized=maybe"); }),
            "replay.prioritized: expected true or false, got 'maybe'");
  EXPECT_EQ(error_of([&] { r.cfg.set("replay.mode=fancy"); }), "replay.mode = 'fancy' is not one of: uniform, per");
  EXPECT_EQ(r.capacity, 100000);  // failed assignments leave the value alone
}

TEST(Config, BadFiles) {
  ReplayLike r;
  EXPECT_EQ(error_of([&] { r.cfg.load_file("/nonexistent/c.yaml"); }),
            "config file '/nonexistent/c.yaml' cannot be read");
  EXPECT_EQ(error_of([&] { r.cfg.load_string("replay: [1, 2", "b.yaml"); }).rfind("b.yaml: not valid YAML", 0), 0u);
  EXPECT_EQ(error_of([&] { r.cfg.load_string("- 1\n- 2\n", "l.yaml"); }), "l.yaml: top level must be a map of sections");
  EXPECT_EQ(error_of([&] { r.cfg.load_string("replay:\n  capacity: [1, 2]\n", "s.yaml"); }),
            "replay.capacity: expected a single value (s.yaml)");
}

TEST(Config, BorrowedKeysLeaveTheSectionToItsOwner) {
  ReplayLike r;
  double utd = 1;
  r.cfg.set_borrowing(true);
  r.cfg.add("learner.utd", &utd, 0.1, 10, "read by the replay too");
  r.cfg.set_borrowing(false);
  r.cfg.load_string("learner:\n  utd: 2\n  lr: 0.001\n");  // learner.lr: the learner's to check
  EXPECT_DOUBLE_EQ(utd, 2);
  EXPECT_EQ(error_of([&] { r.cfg.set("learner.utd=50"); }), "learner.utd = 50 is out of range [0.1, 10]");
  EXPECT_EQ(error_of([&] { r.cfg.set("replay.lr=1"); }), "unknown key 'replay.lr' (--set)");
}

TEST(Config, DumpReloads) {
  ReplayLike a;
  a.cfg.set("replay.capacity=77");
  a.cfg.set("replay.mode=per");
  ReplayLike b;
  b.cfg.load_string(a.cfg.dump());
  EXPECT_EQ(b.capacity, 77);
  EXPECT_EQ(b.mode, "per");
}

}  // namespace
}  // namespace lane
