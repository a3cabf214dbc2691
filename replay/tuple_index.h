// In-memory index of the store: per stored step record its key and small fields (no images),
// the stitched tuples (o = record k-1, o' = record k of the same episode; tuple id = record id
// of o'), the demo and online sampling sets with their PER sum trees, FIFO eviction of online
// tuples, and the bonus of each o'. Images stay in SQLite. Not thread-safe.
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <set>
#include <unordered_map>
#include <vector>

#include "replay/sum_tree.h"

namespace lane::replay {

struct RecordKey {
  int32_t actor_id = 0;
  int64_t episode_id = 0;
  int32_t step = 0;
  bool operator==(const RecordKey& o) const {
    return actor_id == o.actor_id && episode_id == o.episode_id && step == o.step;
  }
};
struct RecordKeyHash {
  size_t operator()(const RecordKey& k) const {
    uint64_t h = static_cast<uint64_t>(k.episode_id) * 0x9E3779B97F4A7C15ull;
    h ^= (static_cast<uint64_t>(static_cast<uint32_t>(k.actor_id)) << 32) ^ static_cast<uint32_t>(k.step);
    return static_cast<size_t>(h * 0xBF58476D1CE4E5B9ull);
  }
};

struct RecordMeta {
  RecordKey key;
  bool is_demo = false;
  bool terminal = false;
  bool truncated = false;
  float reward = 0;
  std::vector<float> action;
  float bonus = 0;              // exploration bonus of the tuple reaching this record
  int64_t bonus_version = -1;   // embedder model version of `bonus`; -1 = none yet
  bool ends_episode() const { return terminal || truncated; }
};

// One sampling population (demo or online tuples): dense slots + a sum tree of p^alpha.
class TupleSet {
 public:
  size_t size() const { return ids_.size(); }
  int64_t id_at(size_t slot) const { return ids_[slot]; }
  size_t add(int64_t id, double leaf);
  // Removes slot; returns the id moved into it (-1 when slot was last).
  int64_t remove(size_t slot);
  SumTree& tree() { return tree_; }
  const SumTree& tree() const { return tree_; }

 private:
  std::vector<int64_t> ids_;
  SumTree tree_;
};

class TupleIndex {
 public:
  struct Tuple {
    int64_t prev_id = 0;  // record of o
    bool demo = false;
    size_t slot = 0;      // in demo_set() or online_set()
    double priority = 1;  // raw PER priority (|delta| + eps), before ^alpha
  };

  // leaf(priority) turns a raw priority into the sum-tree weight (p^alpha).
  explicit TupleIndex(std::function<double(double)> leaf) : leaf_(std::move(leaf)) {}

  // Adds a committed record and stitches it with its neighbours; appends created tuple ids.
  // New tuples get `initial_priority`.
  void add_record(int64_t id, RecordMeta meta, double initial_priority, std::vector<int64_t>* created);
  // Evicts the oldest online tuples until at most `capacity` remain. Appends evicted tuple ids
  // and the ids of records no tuple needs any more (to delete from SQLite).
  void enforce_capacity(size_t capacity, std::vector<int64_t>* evicted, std::vector<int64_t>* dead_records);

  const RecordMeta* record(int64_t id) const;
  RecordMeta* record(int64_t id);
  int64_t find(const RecordKey& k) const;  // record id or -1
  const Tuple* tuple(int64_t id) const;
  bool set_priority(int64_t tuple_id, double priority);
  // A window of `len` tuples around tuple `id`: appends the ids of len tuples with consecutive
  // steps k+1..k+len of id's (actor, episode), all stored and in id's set (demo or online), that
  // include id. It starts at id or, when the contiguous run of stored tuples from id on ends
  // sooner, as much earlier as the run ends after it (the window then ends on the run's last
  // tuple). False (nothing appended) when the run around id is shorter than len. A tuple never
  // follows an episode end, so a terminal / truncated tuple can only be a window's last.
  bool window(int64_t id, int len, std::vector<int64_t>* out) const;
  // Tuple ids > after_id in id order, at most n; *end = nothing after the last returned.
  std::vector<int64_t> scan(int64_t after_id, size_t n, bool* end) const;
  // The same over the tuples whose reached record's bonus is from a model older than
  // bonus_below (or none: version -1).
  std::vector<int64_t> scan_stale(int64_t after_id, size_t n, int64_t bonus_below, bool* end) const;

  const TupleSet& demo_set() const { return demo_; }
  const TupleSet& online_set() const { return online_; }
  size_t records() const { return records_.size(); }
  size_t tuples() const { return tuples_.size(); }
  double max_priority() const { return max_priority_; }

 private:
  void make_tuple(int64_t prev, int64_t id, double priority, std::vector<int64_t>* created);
  void remove_tuple(int64_t id);
  bool needed(int64_t record_id) const;

  std::function<double(double)> leaf_;
  std::unordered_map<RecordKey, int64_t, RecordKeyHash> by_key_;
  std::unordered_map<int64_t, RecordMeta> records_;
  std::map<int64_t, Tuple> tuples_;
  std::set<int64_t> online_order_;  // FIFO: smallest id evicted first
  TupleSet demo_, online_;
  double max_priority_ = 1.0;
};

}  // namespace lane::replay
