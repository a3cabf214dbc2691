// Cache of frozen features per observation record (key (actor_id, episode_id, step)): the
// unaugmented view (view 0, for distances) plus `aug_views` augmented views (for training), the
// action that led to it, and the transitions (o, a, o') linked as records arrive in any order.
// Online records leave first-in first-out at a capacity (the replay's). Stores bytes when the extractor is byte-exact (pixels), else floats. Owns its storage; not
// thread-safe.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <tuple>
#include <vector>

namespace lane::embedder {

struct RecordKey {
  int32_t actor_id = 0;
  int64_t episode_id = 0;
  int32_t step = 0;
  bool operator<(const RecordKey& o) const {
    return std::tie(actor_id, episode_id, step) < std::tie(o.actor_id, o.episode_id, o.step);
  }
  bool operator==(const RecordKey& o) const {
    return actor_id == o.actor_id && episode_id == o.episode_id && step == o.step;
  }
};

struct CachedRecord {
  RecordKey key;
  bool is_demo = false;
  bool terminal = false;  // o' is a goal state (Eq. 13: no bonus)
  int64_t prev = -1;      // index of the record of step - 1 (o of this transition), -1 if unknown
};

// One demonstration trajectory (Eq. 2): record indices of o_0 .. o_T in step order.
struct DemoTrajectory {
  int32_t actor_id = 0;
  int64_t episode_id = 0;
  std::vector<int64_t> records;
  int length() const { return static_cast<int>(records.size()) - 1; }  // T_i
};

class FeatureCache {
 public:
  FeatureCache(int feature_dim, int aug_views, int action_dim, bool store_bytes);

  int feature_dim() const { return dim_; }
  int views() const { return views_; }
  int action_dim() const { return action_dim_; }
  size_t size() const { return records_.size(); }
  bool contains(const RecordKey& k) const { return index_.count(k) > 0; }
  // Index of a key, -1 when absent.
  int64_t find(const RecordKey& k) const;

  // Adds a record: `views` holds views() * feature_dim() floats (view 0 unaugmented), `action`
  // action_dim() floats (the action that reached this observation; ignored for step 0).
  // Returns the new index, or -1 when the key is already cached.
  int64_t add(const RecordKey& key, const float* views, const float* action, bool is_demo, bool terminal);

  const CachedRecord& record(int64_t i) const { return records_[size_t(i)]; }
  // Copies view v of record i into out (feature_dim floats).
  void copy_view(int64_t i, int v, float* out) const;
  const float* action(int64_t i) const { return actions_.data() + size_t(i) * action_dim_; }

  // Records whose previous step is cached: the transitions (o = prev, a, o' = record).
  const std::vector<int64_t>& transitions() const { return transitions_; }
  size_t n_transitions() const { return transitions_.size(); }
  // Demonstrations with every step 0..T cached, in (actor, episode) order.
  std::vector<DemoTrajectory> demos() const;
  // Online (non-demo) records and, of those, transitions.
  size_t online_records() const { return online_records_; }
  size_t online_transitions() const;

  // FIFO, as the replay's buffer: drops the oldest-added online records until at most
  // `max_online_transitions` online transitions remain (demos are never dropped). A kept record
  // whose o was dropped is no longer a transition. Indices change: every index held before the
  // call is invalid after it. Returns the records dropped.
  size_t evict_oldest_online(size_t max_online_transitions);

 private:
  void link(int64_t prev, int64_t next);
  int dim_, views_, action_dim_;
  bool bytes_;
  std::vector<CachedRecord> records_;
  std::vector<uint8_t> byte_views_;
  std::vector<float> float_views_;
  std::vector<float> actions_;
  std::map<RecordKey, int64_t> index_;
  std::vector<int64_t> transitions_;
  std::map<std::pair<int32_t, int64_t>, std::vector<int64_t>> demo_eps_;
  size_t online_records_ = 0;
};

}  // namespace lane::embedder
