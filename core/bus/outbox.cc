#include "core/bus/outbox.h"

namespace lane {

int64_t Outbox::add(transition_t rec) {
  if (full()) return -1;
  rec.actor_id = o_.actor_id;
  rec.actor_epoch = o_.actor_epoch;
  rec.record_seq = next_seq_++;
  q_.push_back(Entry{std::move(rec), 0.0, 0});
  return q_.back().rec.record_seq;
}

std::vector<const transition_t*> Outbox::due(double now_s, size_t max) {
  std::vector<const transition_t*> out;
  for (Entry& e : q_) {
    if (out.size() >= max) break;
    if (e.sends > 0 && now_s - e.last_sent_s < o_.resend_timeout_s) continue;
    if (e.sends == 0 && n_sent_ >= o_.max_in_flight) break;  // unsent entries follow: window full
    if (e.sends > 0) ++resends_;
    else ++n_sent_;
    ++sends_;
    ++e.sends;
    e.last_sent_s = now_s;
    out.push_back(&e.rec);
  }
  return out;
}

void Outbox::on_ack(const ack_t& ack) {
  for (int i = 0; i < ack.n && i < static_cast<int>(ack.actor_id.size()); ++i) {
    if (ack.actor_id[i] != o_.actor_id || ack.actor_epoch[i] != o_.actor_epoch) continue;
    int64_t s = ack.acked_seq[i];
    if (s <= acked_) continue;
    if (s >= next_seq_) {  // acks a record never published: forged or corrupt, not trusted
      ++bad_acks_;
      continue;
    }
    acked_ = s;
    while (!q_.empty() && q_.front().rec.record_seq <= acked_) {
      if (q_.front().sends > 0) --n_sent_;
      q_.pop_front();
    }
  }
}

}  // namespace lane
