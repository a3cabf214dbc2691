#include "replay/seq_tracker.h"

namespace lane::replay {

SeqTracker::EpochCheck SeqTracker::check_epoch(int32_t actor, int64_t epoch) {
  auto it = newest_epoch_.find(actor);
  if (it == newest_epoch_.end() || epoch > it->second) {
    newest_epoch_[actor] = epoch;
    return EpochCheck::kNew;
  }
  return epoch == it->second ? EpochCheck::kCurrent : EpochCheck::kStale;
}

bool SeqTracker::mark(int32_t actor, int64_t epoch, int64_t seq) {
  if (seq < 0) return false;
  Stream& s = streams_[{actor, epoch}];
  if (seq <= s.acked || s.above.count(seq)) return false;
  if (seq > s.highest + 1) gap_seqs_ += static_cast<uint64_t>(seq - s.highest - 1);
  if (seq > s.highest) s.highest = seq;
  if (seq == s.acked + 1) {
    s.acked = seq;
    while (!s.above.empty() && *s.above.begin() == s.acked + 1) {
      s.acked = *s.above.begin();
      s.above.erase(s.above.begin());
    }
    s.changed = true;
  } else {
    s.above.insert(seq);
  }
  return true;
}

bool SeqTracker::handled(int32_t actor, int64_t epoch, int64_t seq) const {
  auto it = streams_.find({actor, epoch});
  if (it == streams_.end()) return false;
  return seq <= it->second.acked || it->second.above.count(seq) > 0;
}

int64_t SeqTracker::acked(int32_t actor, int64_t epoch) const {
  auto it = streams_.find({actor, epoch});
  return it == streams_.end() ? -1 : it->second.acked;
}

void SeqTracker::restore(int32_t actor, int64_t epoch, int64_t acked_seq) {
  Stream& s = streams_[{actor, epoch}];
  s.acked = std::max(s.acked, acked_seq);
  s.highest = std::max(s.highest, acked_seq);
  check_epoch(actor, epoch);
}

std::vector<SeqTracker::Ack> SeqTracker::acks() const {
  std::vector<Ack> out;
  for (auto& [actor, epoch] : newest_epoch_) out.push_back(Ack{actor, epoch, acked(actor, epoch)});
  return out;
}

std::vector<SeqTracker::Ack> SeqTracker::take_changed() {
  std::vector<Ack> out;
  for (auto& [k, s] : streams_) {
    if (!s.changed) continue;
    s.changed = false;
    out.push_back(Ack{k.first, k.second, s.acked});
  }
  return out;
}

int64_t SeqTracker::missing() const {
  int64_t m = 0;
  for (auto& [actor, epoch] : newest_epoch_) {
    auto it = streams_.find({actor, epoch});
    if (it == streams_.end()) continue;
    const Stream& s = it->second;
    m += s.highest - s.acked - static_cast<int64_t>(s.above.size());
  }
  return m;
}

}  // namespace lane::replay
