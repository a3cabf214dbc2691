#include "core/policy_transfer.h"

#include <cstring>

#include "core/channels.h"
#include "core/clock.h"

namespace lane {

int PolicyPublisher::publish(int64_t version, const std::vector<uint8_t>& payload) {
  std::vector<uint8_t> mac;
  if (key_) mac = key_->sign(payload.data(), payload.size());
  // Payload ids differ between publisher restarts (wall clock) so receivers never mix them.
  if (next_payload_id_ == 0) next_payload_id_ = now_us();
  const int64_t id = next_payload_id_++;
  auto ranges = chunk_ranges(payload.size(), chunk_size_);
  policy_chunk_t c;
  c.version = version;
  c.payload_id = id;
  c.count = int32_t(ranges.size());
  c.total_size = int64_t(payload.size());
  c.mac_size = int16_t(mac.size());
  c.mac = mac;
  for (size_t i = 0; i < ranges.size(); ++i) {
    c.index = int32_t(i);
    c.data.assign(payload.begin() + ranges[i].first, payload.begin() + ranges[i].second);
    c.size = int32_t(c.data.size());
    node_.publish(channel::kPolicy, c);
  }
  return int(ranges.size());
}

PolicyReceiver::PolicyReceiver(Node& node, std::optional<MacKey> key)
    : key_(std::move(key)), reasm_(size_t(1) << 30, 4) {
  node.subscribe<policy_chunk_t>(
      channel::kPolicy, [this](const policy_chunk_t& c) { on_chunk(c); }, channel::kChunkQueue);
}

void PolicyReceiver::on_chunk(const policy_chunk_t& c) {
  ++stats_.chunks;
  if (c.size != int32_t(c.data.size()) || c.mac_size != int16_t(c.mac.size())) {
    ++stats_.rejected;
    return;
  }
  if (c.version <= accepted_version_) {
    if (c.index == 0) ++stats_.stale;
    return;
  }
  auto r = reasm_.add(c.payload_id, c.index, c.count, c.total_size, c.data.data(), c.data.size(), mono_s());
  if (r == Reassembler::Result::kRejected) {
    ++stats_.rejected;
    return;
  }
  auto& vm = macs_[c.payload_id];
  vm = {c.version, c.mac};
  if (r != Reassembler::Result::kComplete) return;
  std::vector<uint8_t> bytes = reasm_.take(c.payload_id);
  auto [version, mac] = macs_[c.payload_id];
  macs_.erase(c.payload_id);
  ++stats_.completed;
  if (key_) {
    if (mac.empty() || !key_->verify(bytes.data(), bytes.size(), mac.data(), mac.size())) {
      ++stats_.bad_mac;
      return;
    }
  }
  accepted_version_ = version;
  ++stats_.accepted;
  latest_ = std::make_pair(version, std::move(bytes));
  // Forget older partial payloads' MACs (their chunks age out of the reassembler).
  for (auto it = macs_.begin(); it != macs_.end();)
    it = it->second.first <= version ? (reasm_.drop(it->first), macs_.erase(it)) : std::next(it);
}

std::optional<std::pair<int64_t, std::vector<uint8_t>>> PolicyReceiver::take() {
  auto out = std::move(latest_);
  latest_.reset();
  return out;
}

}  // namespace lane
