#include "core/bus/chunking.h"

#include <algorithm>

namespace lane {

std::vector<std::pair<size_t, size_t>> chunk_ranges(size_t total, size_t chunk_size) {
  std::vector<std::pair<size_t, size_t>> r;
  if (chunk_size == 0) chunk_size = kDefaultChunkSize;
  size_t b = 0;
  do {
    size_t e = std::min(total, b + chunk_size);
    r.emplace_back(b, e);
    b = e;
  } while (b < total);
  return r;
}

Reassembler::Result Reassembler::add(int64_t id, int index, int count, int64_t total,
                                     const uint8_t* data, size_t size, double now_s) {
  // Bounds before anything is allocated: a chunk table of `count` entries is made on the first
  // chunk, so count is bounded by max_chunks and by total (every chunk but a lone empty one
  // carries a byte).
  if (count <= 0 || index < 0 || index >= count || total < 0 ||
      static_cast<size_t>(total) > max_total_ || static_cast<int64_t>(size) > total ||
      static_cast<size_t>(count) > max_chunks_ || (count > 1 && count > total) || (count > 1 && size == 0))
    return Result::kRejected;
  auto it = open_.find(id);
  if (it == open_.end()) {
    if (open_.size() >= max_open_) open_.erase(open_.begin());  // oldest id first
    Partial p;
    p.count = count;
    p.total = total;
    p.chunks.resize(count);
    p.have.assign(count, false);
    it = open_.emplace(id, std::move(p)).first;
  }
  Partial& p = it->second;
  if (p.count != count || p.total != total) return Result::kRejected;
  p.last_s = now_s;
  if (p.have[index]) return p.received == p.count ? Result::kComplete : Result::kDuplicate;
  if (p.bytes + static_cast<int64_t>(size) > p.total) return Result::kRejected;
  p.chunks[index].assign(data, data + size);
  p.have[index] = true;
  p.bytes += size;
  ++p.received;
  if (p.received < p.count) return Result::kIncomplete;
  if (p.bytes != p.total) {
    open_.erase(it);
    return Result::kRejected;
  }
  return Result::kComplete;
}

bool Reassembler::complete(int64_t id) const {
  auto it = open_.find(id);
  return it != open_.end() && it->second.received == it->second.count;
}

std::vector<uint8_t> Reassembler::take(int64_t id) {
  std::vector<uint8_t> out;
  auto it = open_.find(id);
  if (it == open_.end() || it->second.received != it->second.count) return out;
  out.reserve(it->second.total);
  for (auto& c : it->second.chunks) out.insert(out.end(), c.begin(), c.end());
  open_.erase(it);
  return out;
}

std::vector<int> Reassembler::missing(int64_t id) const {
  std::vector<int> m;
  auto it = open_.find(id);
  if (it == open_.end()) return m;
  for (int i = 0; i < it->second.count; ++i)
    if (!it->second.have[i]) m.push_back(i);
  return m;
}

std::vector<int64_t> Reassembler::stale(double now_s, double timeout_s) const {
  std::vector<int64_t> ids;
  for (auto& [id, p] : open_)
    if (p.received < p.count && now_s - p.last_s >= timeout_s) ids.push_back(id);
  return ids;
}

std::vector<uint8_t> SentPayloads::put(int64_t id, std::vector<uint8_t> bytes) {
  by_id_[id] = std::move(bytes);
  std::vector<uint8_t> evicted;
  while (by_id_.size() > capacity_) {
    evicted = std::move(by_id_.begin()->second);
    by_id_.erase(by_id_.begin());
  }
  return evicted;
}

const std::vector<uint8_t>* SentPayloads::get(int64_t id) const {
  auto it = by_id_.find(id);
  return it == by_id_.end() ? nullptr : &it->second;
}

}  // namespace lane
