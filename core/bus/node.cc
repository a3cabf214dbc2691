#include "core/bus/node.h"

#include <sodium.h>

#include <stdexcept>

namespace lane {

const char* reject_name(Reject r) {
  switch (r) {
    case Reject::kUndecodable: return "undecodable";
    case Reject::kUnsigned: return "unsigned";
    case Reject::kBadMac: return "bad_mac";
    case Reject::kReplayed: return "replayed";
    case Reject::kStale: return "stale";
  }
  return "?";
}

uint64_t random_epoch() {
  if (sodium_init() < 0) throw std::runtime_error("libsodium failed to initialise");
  uint64_t e = 0;
  while (e == 0) randombytes_buf(&e, sizeof e);
  return e;
}

uint64_t Node::rejected() const {
  uint64_t s = 0;
  for (auto& [k, v] : rejected_) s += v;
  return s;
}

uint64_t Node::rejected(const std::string& channel) const {
  auto it = rejected_.find(channel);
  return it == rejected_.end() ? 0 : it->second;
}

uint64_t Node::rejected(Reject reason) const { return reasons_[static_cast<size_t>(reason)]; }

}  // namespace lane
