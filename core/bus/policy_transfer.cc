#include "core/bus/policy_transfer.h"

#include "core/bus/channels.h"
#include "core/clock.h"

namespace lane {

int PolicyPublisher::publish(int64_t version, const std::vector<uint8_t>& payload) {
  // Payload ids of different publisher processes differ (random start) so receivers never mix them.
  if (next_payload_id_ == 0) next_payload_id_ = static_cast<int64_t>(random_epoch() >> 2) + 1;
  const int64_t id = next_payload_id_++;
  auto ranges = chunk_ranges(payload.size(), chunk_size_);
  policy_chunk_t c;
  c.version = version;
  c.payload_id = id;
  c.count = int32_t(ranges.size());
  c.total_size = int64_t(payload.size());
  for (size_t i = 0; i < ranges.size(); ++i) {
    c.index = int32_t(i);
    c.data.assign(payload.begin() + ranges[i].first, payload.begin() + ranges[i].second);
    c.size = int32_t(c.data.size());
    node_.publish(channel::kPolicy, c);
  }
  return int(ranges.size());
}

PolicyReceiver::PolicyReceiver(Node& node) : reasm_(size_t(1) << 30, 4) {
  node.subscribe<policy_chunk_t>(
      channel::kPolicy, [this](const policy_chunk_t& c) { on_chunk(c); }, channel::kChunkQueue);
}

void PolicyReceiver::on_chunk(const policy_chunk_t& c) {
  ++stats_.chunks;
  if (c.size != int32_t(c.data.size())) {
    ++stats_.rejected;
    return;
  }
  if (c.version <= accepted_version_) {
    if (c.index == 0) ++stats_.stale;
    return;
  }
  auto known = versions_.find(c.payload_id);
  if (known != versions_.end() && known->second != c.version) {  // one payload, one version
    ++stats_.rejected;
    return;
  }
  auto r = reasm_.add(c.payload_id, c.index, c.count, c.total_size, c.data.data(), c.data.size(), mono_s());
  if (r == Reassembler::Result::kRejected) {
    ++stats_.rejected;
    return;
  }
  versions_[c.payload_id] = c.version;
  if (r != Reassembler::Result::kComplete) return;
  std::vector<uint8_t> bytes = reasm_.take(c.payload_id);
  versions_.erase(c.payload_id);
  ++stats_.completed;
  accepted_version_ = c.version;
  ++stats_.accepted;
  latest_ = std::make_pair(c.version, std::move(bytes));
  // Older partial payloads can no longer be accepted.
  for (auto it = versions_.begin(); it != versions_.end();)
    it = it->second <= c.version ? (reasm_.drop(it->first), versions_.erase(it)) : std::next(it);
}

std::optional<std::pair<int64_t, std::vector<uint8_t>>> PolicyReceiver::take() {
  auto out = std::move(latest_);
  latest_.reset();
  return out;
}

}  // namespace lane
