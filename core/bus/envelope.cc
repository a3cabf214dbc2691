#include "core/bus/envelope.h"

#include <algorithm>
#include <cstring>

namespace lane {
namespace {
constexpr char kSigned[4] = {'L', 'N', 'S', '2'};
constexpr char kUnsigned[4] = {'L', 'N', 'U', '2'};
constexpr uint8_t kZero = 0;

// Trailer offsets: [epoch 8][nonce kNonceBytes][mac kMacBytes][magic 4].
constexpr size_t kNonceAt = 8, kMacAt = kNonceAt + kNonceBytes, kMagicAt = kMacAt + kMacBytes;
static_assert(kMagicAt + 4 == kTrailerBytes);
}  // namespace

void seal_envelope(const std::string& channel, std::vector<uint8_t>& buf, uint64_t epoch, const MacKey* key) {
  const size_t body = buf.size();
  buf.resize(body + kTrailerBytes);
  uint8_t* t = buf.data() + body;
  for (int i = 0; i < 8; ++i) t[i] = static_cast<uint8_t>(epoch >> (8 * i));
  Nonce nonce{};
  Mac mac{};
  if (key) {
    nonce = MacKey::fresh_nonce();
    mac = key->tag(nonce.data(), {{channel.data(), channel.size()}, {&kZero, 1}, {buf.data(), body + 8}});
  }
  std::memcpy(t + kNonceAt, nonce.data(), kNonceBytes);
  std::memcpy(t + kMacAt, mac.data(), kMacBytes);
  std::memcpy(t + kMagicAt, key ? kSigned : kUnsigned, 4);
}

OpenedEnvelope open_envelope(const std::string& channel, const uint8_t* data, size_t size, const MacKey* key) {
  if (size < kTrailerBytes) return {EnvelopeVerdict::kMalformed, 0, 0};
  const size_t body = size - kTrailerBytes;
  const uint8_t* t = data + body;
  const uint8_t* magic = t + kMagicAt;
  const bool is_signed = std::memcmp(magic, kSigned, 4) == 0;
  if (!is_signed && std::memcmp(magic, kUnsigned, 4) != 0) return {EnvelopeVerdict::kMalformed, 0, 0};
  uint64_t epoch = 0;
  for (int i = 0; i < 8; ++i) epoch |= uint64_t(t[i]) << (8 * i);
  if (key) {
    if (!is_signed) return {EnvelopeVerdict::kUnsigned, body, epoch};
    if (!key->check(t + kNonceAt, {{channel.data(), channel.size()}, {&kZero, 1}, {data, body + 8}}, t + kMacAt))
      return {EnvelopeVerdict::kBadMac, body, epoch};
  }
  return {EnvelopeVerdict::kOk, body, epoch};
}

void ReplayGuard::open(int subscription, const std::string& channel) {
  for (auto it = by_channel_.lower_bound({channel, "", 0}); it != by_channel_.end() && std::get<0>(it->first) == channel;
       ++it)
    streams_[{subscription, std::get<1>(it->first), std::get<2>(it->first)}] = Stream{it->second, ++clock_};
}

ReplayGuard::Verdict ReplayGuard::check(int subscription, const std::string& channel, const std::string& sender,
                                        uint64_t epoch, int64_t seq, int64_t utime_us) {
  auto key = std::make_tuple(subscription, sender, epoch);
  auto it = streams_.find(key);
  if (it != streams_.end()) {
    if (seq <= it->second.seq) return Verdict::kReplayed;
    it->second = Stream{seq, ++clock_};
  } else {
    if (utime_us < start_us_ - max_skew_us_) return Verdict::kStale;
    if (streams_.size() >= capacity_) {  // forget the least recently used quarter
      std::vector<std::pair<uint64_t, decltype(streams_)::iterator>> by_use;
      for (auto s = streams_.begin(); s != streams_.end(); ++s) by_use.emplace_back(s->second.used, s);
      std::sort(by_use.begin(), by_use.end(), [](auto& a, auto& b) { return a.first < b.first; });
      for (size_t i = 0; i < std::max<size_t>(1, by_use.size() / 4); ++i) streams_.erase(by_use[i].second);
    }
    streams_.emplace(key, Stream{seq, ++clock_});
  }
  // The channel's view for subscriptions opened later; bounded like the streams (key holders
  // make streams, so forgetting some only narrows what a late subscription inherits).
  auto [c, fresh] = by_channel_.try_emplace({channel, sender, epoch}, seq);
  if (!fresh) c->second = std::max(c->second, seq);
  if (fresh && by_channel_.size() > capacity_) by_channel_.erase(by_channel_.begin());
  return Verdict::kFresh;
}

}  // namespace lane
