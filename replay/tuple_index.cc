#include "replay/tuple_index.h"

#include <algorithm>
#include <climits>
#include <cstddef>

namespace lane::replay {

size_t TupleSet::add(int64_t id, double leaf) {
  ids_.push_back(id);
  tree_.set(ids_.size() - 1, leaf);
  return ids_.size() - 1;
}

int64_t TupleSet::remove(size_t slot) {
  size_t last = ids_.size() - 1;
  int64_t moved = -1;
  if (slot != last) {
    ids_[slot] = ids_[last];
    tree_.set(slot, tree_.get(last));
    moved = ids_[slot];
  }
  tree_.set(last, 0.0);
  ids_.pop_back();
  return moved;
}

void TupleIndex::add_record(int64_t id, RecordMeta meta, double initial_priority, std::vector<int64_t>* created) {
  RecordKey k = meta.key;
  by_key_[k] = id;
  const bool ends = meta.ends_episode();
  records_[id] = std::move(meta);
  if (k.step > 0) {
    int64_t prev = find(RecordKey{k.actor_id, k.episode_id, k.step - 1});
    if (prev >= 0 && !records_[prev].ends_episode()) make_tuple(prev, id, initial_priority, created);
  }
  if (!ends) {
    int64_t next = find(RecordKey{k.actor_id, k.episode_id, k.step + 1});
    if (next >= 0) make_tuple(id, next, initial_priority, created);
  }
}

void TupleIndex::make_tuple(int64_t prev, int64_t id, double priority, std::vector<int64_t>* created) {
  if (tuples_.count(id)) return;
  Tuple t;
  t.prev_id = prev;
  t.demo = records_[id].is_demo;  // a tuple whose o' is a demo record is a demo tuple
  t.priority = priority;
  max_priority_ = std::max(max_priority_, priority);
  t.slot = (t.demo ? demo_ : online_).add(id, leaf_(priority));
  tuples_.emplace(id, t);
  if (!t.demo) online_order_.insert(id);
  if (created) created->push_back(id);
}

void TupleIndex::remove_tuple(int64_t id) {
  auto it = tuples_.find(id);
  if (it == tuples_.end()) return;
  TupleSet& set = it->second.demo ? demo_ : online_;
  int64_t moved = set.remove(it->second.slot);
  if (moved >= 0) tuples_[moved].slot = it->second.slot;
  if (!it->second.demo) online_order_.erase(id);
  tuples_.erase(it);
}

// A record is needed while it is o' of a live tuple, o of a live tuple, or may still become o
// of a future tuple (its episode goes on and record step+1 has not arrived).
bool TupleIndex::needed(int64_t rid) const {
  auto r = records_.find(rid);
  if (r == records_.end()) return false;
  if (tuples_.count(rid)) return true;
  const RecordKey& k = r->second.key;
  if (r->second.ends_episode()) return false;
  int64_t next = find(RecordKey{k.actor_id, k.episode_id, k.step + 1});
  if (next < 0) return true;
  return tuples_.count(next) > 0;
}

void TupleIndex::enforce_capacity(size_t capacity, std::vector<int64_t>* evicted, std::vector<int64_t>* dead) {
  while (online_order_.size() > capacity) {
    int64_t id = *online_order_.begin();
    int64_t prev = tuples_[id].prev_id;
    remove_tuple(id);
    if (evicted) evicted->push_back(id);
    for (int64_t rid : {prev, id}) {
      if (needed(rid)) continue;
      auto r = records_.find(rid);
      if (r == records_.end()) continue;
      by_key_.erase(r->second.key);
      records_.erase(r);
      if (dead) dead->push_back(rid);
    }
  }
}

const RecordMeta* TupleIndex::record(int64_t id) const {
  auto it = records_.find(id);
  return it == records_.end() ? nullptr : &it->second;
}
RecordMeta* TupleIndex::record(int64_t id) {
  auto it = records_.find(id);
  return it == records_.end() ? nullptr : &it->second;
}

int64_t TupleIndex::find(const RecordKey& k) const {
  auto it = by_key_.find(k);
  return it == by_key_.end() ? -1 : it->second;
}

const TupleIndex::Tuple* TupleIndex::tuple(int64_t id) const {
  auto it = tuples_.find(id);
  return it == tuples_.end() ? nullptr : &it->second;
}

bool TupleIndex::set_priority(int64_t id, double priority) {
  auto it = tuples_.find(id);
  if (it == tuples_.end()) return false;
  it->second.priority = priority;
  max_priority_ = std::max(max_priority_, priority);
  (it->second.demo ? demo_ : online_).tree().set(it->second.slot, leaf_(priority));
  return true;
}

bool TupleIndex::window(int64_t id, int len, std::vector<int64_t>* out) const {
  auto t = tuples_.find(id);
  const RecordMeta* m = record(id);
  if (t == tuples_.end() || !m || len < 1) return false;
  const RecordKey k = m->key;
  const bool demo = t->second.demo;
  // The tuple reaching step s of k's episode, in the same set; -1 when not stored.
  auto at = [&](int64_t s) -> int64_t {
    if (s < 1 || s > INT32_MAX) return -1;  // a tuple reaches step >= 1
    int64_t r = find(RecordKey{k.actor_id, k.episode_id, static_cast<int32_t>(s)});
    if (r < 0) return -1;
    auto u = tuples_.find(r);
    return u != tuples_.end() && u->second.demo == demo ? r : -1;
  };
  const size_t base = out->size();
  out->push_back(id);
  int ahead = 1;  // tuples from k on
  for (; ahead < len; ++ahead) {
    int64_t n = at(int64_t(k.step) + ahead);
    if (n < 0) break;
    out->push_back(n);
  }
  const int back = len - ahead;  // the run ends sooner: start this much before k
  for (int b = 1; b <= back; ++b) {
    int64_t p = at(int64_t(k.step) - b);
    if (p < 0) {
      out->resize(base);
      return false;
    }
    out->insert(out->begin() + std::ptrdiff_t(base), p);
  }
  return true;
}

std::vector<int64_t> TupleIndex::scan(int64_t after_id, size_t n, bool* end) const {
  std::vector<int64_t> out;
  auto it = tuples_.upper_bound(after_id);
  for (; it != tuples_.end() && out.size() < n; ++it) out.push_back(it->first);
  if (end) *end = it == tuples_.end();
  return out;
}

std::vector<int64_t> TupleIndex::scan_stale(int64_t after_id, size_t n, int64_t bonus_below, bool* end) const {
  std::vector<int64_t> out;
  auto it = tuples_.upper_bound(after_id);
  for (; it != tuples_.end() && out.size() < n; ++it) {
    const RecordMeta* m = record(it->first);
    if (m && m->bonus_version < bonus_below) out.push_back(it->first);
  }
  if (end) *end = it == tuples_.end();
  return out;
}

}  // namespace lane::replay
