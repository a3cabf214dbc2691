// Actor-side outbox of LANE_TRANSITION step records (DESIGN.md 4): numbers records per
// (actor_id, actor_epoch), keeps every un-acked record (bounded), hands out what is due for a
// first send or a resend past a timeout, and forgets records once LANE_ACK covers them.
// Owns copies of the records. Not thread-safe; the actor's loop owns it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <deque>
#include <limits>
#include <vector>

#include "lane/ack_t.hpp"
#include "lane/transition_t.hpp"

namespace lane {

struct OutboxOptions {
  int32_t actor_id = 0;
  int64_t actor_epoch = 0;       // process start time (us) is a good epoch
  size_t capacity = 4096;        // un-acked records kept; add() refuses beyond
  double resend_timeout_s = 0.5; // a record not acked this long after its last send is due again
  size_t max_in_flight = 128;    // sent but un-acked records (a window: keep it x record size
                                 // under the receiver's socket buffer, e.g. 128 x 24 KB = 3 MB)
};

class Outbox {
 public:
  explicit Outbox(OutboxOptions o) : o_(o) {}

  // Stamps actor_id, actor_epoch and the next record_seq on `rec` and keeps it. Returns the
  // seq, or -1 (record not taken) when the outbox is full: poll acks, then retry.
  int64_t add(transition_t rec);
  // Records to publish now, oldest first, at most `max`: resends (last sent >= resend_timeout_s
  // ago) and first sends while fewer than max_in_flight are un-acked; each is marked sent at now_s. Pointers stay valid until the next add/on_ack.
  std::vector<const transition_t*> due(double now_s, size_t max = std::numeric_limits<size_t>::max());
  // Drops the records the ack covers (seq <= acked_seq for this actor and epoch); an ack of a
  // seq not yet published is ignored and counted (bad_acks).
  void on_ack(const ack_t& ack);

  bool full() const { return q_.size() >= o_.capacity; }
  bool empty() const { return q_.empty(); }
  size_t pending() const { return q_.size(); }
  size_t in_flight() const { return n_sent_; }
  int64_t next_seq() const { return next_seq_; }
  int64_t acked_seq() const { return acked_; }  // -1 until the first ack
  uint64_t sends() const { return sends_; }
  uint64_t resends() const { return resends_; }
  uint64_t bad_acks() const { return bad_acks_; }  // acks beyond the last published seq, ignored
  const OutboxOptions& options() const { return o_; }

 private:
  struct Entry {
    transition_t rec;
    double last_sent_s = 0;
    int sends = 0;
  };
  OutboxOptions o_;
  std::deque<Entry> q_;  // ascending record_seq
  int64_t next_seq_ = 0;
  int64_t acked_ = -1;
  size_t n_sent_ = 0;  // entries of q_ sent at least once (a prefix of q_)
  uint64_t sends_ = 0, resends_ = 0, bad_acks_ = 0;
};

}  // namespace lane
