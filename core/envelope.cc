#include "core/envelope.h"

#include <algorithm>
#include <cstring>

namespace lane {
namespace {
constexpr char kSigned[4] = {'L', 'N', 'S', '1'};
constexpr char kUnsigned[4] = {'L', 'N', 'U', '1'};
constexpr uint8_t kZero = 0;

Mac envelope_tag(const MacKey& key, const std::string& channel, const uint8_t* data, size_t covered) {
  return key.tag({{channel.data(), channel.size()}, {&kZero, 1}, {data, covered}});
}
}  // namespace

void seal_envelope(const std::string& channel, std::vector<uint8_t>& buf, uint64_t epoch, const MacKey* key) {
  const size_t body = buf.size();
  buf.resize(body + kTrailerBytes);
  uint8_t* t = buf.data() + body;
  for (int i = 0; i < 8; ++i) t[i] = static_cast<uint8_t>(epoch >> (8 * i));
  Mac mac{};
  if (key) mac = envelope_tag(*key, channel, buf.data(), body + 8);
  std::memcpy(t + 8, mac.data(), kMacBytes);
  std::memcpy(t + 8 + kMacBytes, key ? kSigned : kUnsigned, 4);
}

OpenedEnvelope open_envelope(const std::string& channel, const uint8_t* data, size_t size, const MacKey* key) {
  if (size < kTrailerBytes) return {EnvelopeVerdict::kMalformed, 0, 0};
  const size_t body = size - kTrailerBytes;
  const uint8_t* t = data + body;
  const uint8_t* magic = t + 8 + kMacBytes;
  const bool is_signed = std::memcmp(magic, kSigned, 4) == 0;
  if (!is_signed && std::memcmp(magic, kUnsigned, 4) != 0) return {EnvelopeVerdict::kMalformed, 0, 0};
  uint64_t epoch = 0;
  for (int i = 0; i < 8; ++i) epoch |= uint64_t(t[i]) << (8 * i);
  if (key) {
    if (!is_signed) return {EnvelopeVerdict::kUnsigned, body, epoch};
    if (!key->check({{channel.data(), channel.size()}, {&kZero, 1}, {data, body + 8}}, t + 8))
      return {EnvelopeVerdict::kBadMac, body, epoch};
  }
  return {EnvelopeVerdict::kOk, body, epoch};
}

ReplayGuard::Verdict ReplayGuard::check(int subscription, const std::string& sender, uint64_t epoch, int64_t seq,
                                        int64_t utime_us) {
  auto key = std::make_tuple(subscription, sender, epoch);
  auto it = streams_.find(key);
  if (it != streams_.end()) {
    if (seq <= it->second.seq) return Verdict::kReplayed;
    it->second = Stream{seq, ++clock_};
    return Verdict::kFresh;
  }
  if (utime_us < start_us_ - max_skew_us_) return Verdict::kStale;
  if (streams_.size() >= capacity_) {  // forget the least recently used quarter
    std::vector<std::pair<uint64_t, decltype(streams_)::iterator>> by_use;
    for (auto s = streams_.begin(); s != streams_.end(); ++s) by_use.emplace_back(s->second.used, s);
    std::sort(by_use.begin(), by_use.end(), [](auto& a, auto& b) { return a.first < b.first; });
    for (size_t i = 0; i < std::max<size_t>(1, by_use.size() / 4); ++i) streams_.erase(by_use[i].second);
  }
  streams_.emplace(key, Stream{seq, ++clock_});
  return Verdict::kFresh;
}

}  // namespace lane
