#include "embedder/feature_cache.h"

#include <algorithm>
#include <cmath>

namespace lane::embedder {

FeatureCache::FeatureCache(int feature_dim, int aug_views, int action_dim, bool store_bytes)
    : dim_(feature_dim), views_(1 + aug_views), action_dim_(action_dim), bytes_(store_bytes) {}

int64_t FeatureCache::find(const RecordKey& k) const {
  auto it = index_.find(k);
  return it == index_.end() ? -1 : it->second;
}

int64_t FeatureCache::add(const RecordKey& key, const float* views, const float* action, bool is_demo,
                          bool terminal) {
  if (index_.count(key)) return -1;
  const int64_t i = static_cast<int64_t>(records_.size());
  const size_t n = size_t(views_) * dim_;
  if (bytes_) {
    const size_t at = byte_views_.size();
    byte_views_.resize(at + n);
    for (size_t j = 0; j < n; ++j)
      byte_views_[at + j] = static_cast<uint8_t>(std::lround(std::clamp(views[j], 0.0f, 1.0f) * 255.0f));
  } else {
    float_views_.insert(float_views_.end(), views, views + n);
  }
  if (action && key.step > 0) {
    actions_.insert(actions_.end(), action, action + action_dim_);
  } else {
    actions_.insert(actions_.end(), size_t(action_dim_), 0.0f);
  }
  CachedRecord r;
  r.key = key;
  r.is_demo = is_demo;
  r.terminal = terminal;
  records_.push_back(r);
  index_[key] = i;
  if (key.step > 0) {
    const int64_t p = find({key.actor_id, key.episode_id, key.step - 1});
    if (p >= 0) link(p, i);
  }
  const int64_t nx = find({key.actor_id, key.episode_id, key.step + 1});
  if (nx >= 0) link(i, nx);
  if (is_demo) demo_eps_[{key.actor_id, key.episode_id}].push_back(i);
  else ++online_records_;
  return i;
}

void FeatureCache::link(int64_t prev, int64_t next) {
  records_[size_t(next)].prev = prev;
  transitions_.push_back(next);
}

void FeatureCache::copy_view(int64_t i, int v, float* out) const {
  const size_t at = (size_t(i) * views_ + size_t(v)) * dim_;
  if (bytes_) {
    const uint8_t* p = byte_views_.data() + at;
    for (int j = 0; j < dim_; ++j) out[j] = float(p[j]) * (1.0f / 255.0f);
  } else {
    std::copy(float_views_.data() + at, float_views_.data() + at + dim_, out);
  }
}

std::vector<DemoTrajectory> FeatureCache::demos() const {
  std::vector<DemoTrajectory> out;
  for (const auto& [ep, idx] : demo_eps_) {
    std::vector<int64_t> by_step = idx;
    std::sort(by_step.begin(), by_step.end(),
              [&](int64_t a, int64_t b) { return records_[size_t(a)].key.step < records_[size_t(b)].key.step; });
    bool complete = !by_step.empty();
    for (size_t t = 0; t < by_step.size() && complete; ++t) complete = records_[size_t(by_step[t])].key.step == int(t);
    if (!complete || by_step.size() < 2) continue;
    DemoTrajectory d;
    d.actor_id = ep.first;
    d.episode_id = ep.second;
    d.records = std::move(by_step);
    out.push_back(std::move(d));
  }
  return out;
}

size_t FeatureCache::online_transitions() const {
  size_t n = 0;
  for (const int64_t t : transitions_) n += !records_[size_t(t)].is_demo;
  return n;
}

size_t FeatureCache::evict_oldest_online(size_t max_online_transitions) {
  size_t have = online_transitions();
  if (have <= max_online_transitions) return 0;
  // Records are in the order they were added: drop online ones from the front until few enough
  // transitions remain (a dropped record ends its own transition and the one it is o of).
  std::vector<char> drop(records_.size(), 0);
  for (size_t i = 0; i < records_.size() && have > max_online_transitions; ++i) {
    if (records_[i].is_demo) continue;
    drop[i] = 1;
    const int64_t p = records_[i].prev;
    if (p >= 0 && !drop[size_t(p)]) --have;  // (a dropped o took this transition with it)
    const int64_t nx = find({records_[i].key.actor_id, records_[i].key.episode_id, records_[i].key.step + 1});
    if (nx >= 0 && records_[size_t(nx)].prev == int64_t(i) && !drop[size_t(nx)]) --have;
  }
  // Compact in place, oldest first (the write position never passes the read position).
  std::vector<int64_t> moved(records_.size(), -1);
  const size_t n = size_t(views_) * dim_;
  size_t w = 0;
  for (size_t i = 0; i < records_.size(); ++i) {
    if (drop[i]) {
      index_.erase(records_[i].key);
      continue;
    }
    moved[i] = int64_t(w);
    if (w != i) {
      records_[w] = records_[i];
      if (bytes_) std::copy_n(byte_views_.begin() + i * n, n, byte_views_.begin() + w * n);
      else std::copy_n(float_views_.begin() + i * n, n, float_views_.begin() + w * n);
      std::copy_n(actions_.begin() + i * action_dim_, action_dim_, actions_.begin() + w * action_dim_);
    }
    ++w;
  }
  const size_t dropped = records_.size() - w;
  records_.resize(w);
  if (bytes_) byte_views_.resize(w * n);
  else float_views_.resize(w * n);
  actions_.resize(w * size_t(action_dim_));
  for (auto& r : records_)
    if (r.prev >= 0) r.prev = moved[size_t(r.prev)];
  for (auto& [key, i] : index_) i = moved[size_t(i)];
  std::vector<int64_t> kept;
  kept.reserve(transitions_.size());
  for (const int64_t t : transitions_)
    if (moved[size_t(t)] >= 0 && records_[size_t(moved[size_t(t)])].prev >= 0) kept.push_back(moved[size_t(t)]);
  transitions_ = std::move(kept);
  for (auto& [ep, idx] : demo_eps_)
    for (auto& i : idx) i = moved[size_t(i)];
  online_records_ -= dropped;
  return dropped;
}

}  // namespace lane::embedder
