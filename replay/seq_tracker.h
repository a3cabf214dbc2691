// Which record_seq numbers of each (actor_id, actor_epoch) stream are durably handled, the
// highest contiguous one (what LANE_ACK carries) and the newest epoch of every actor (older
// epochs are stale processes whose records are rejected). Not thread-safe.
#pragma once

#include <cstdint>
#include <map>
#include <set>
#include <utility>
#include <vector>

namespace lane::replay {

class SeqTracker {
 public:
  enum class EpochCheck { kCurrent, kNew, kStale };
  struct Ack {
    int32_t actor_id;
    int64_t actor_epoch;
    int64_t acked_seq;
  };

  // kNew makes `epoch` the actor's newest; kStale = older than the newest seen (reject).
  EpochCheck check_epoch(int32_t actor, int64_t epoch);
  // Records seq as handled. False when it already was (a duplicate seq).
  bool mark(int32_t actor, int64_t epoch, int64_t seq);
  bool handled(int32_t actor, int64_t epoch, int64_t seq) const;
  // Highest contiguous handled seq from 0; -1 when none.
  int64_t acked(int32_t actor, int64_t epoch) const;
  // Restores a stream after a restart (everything <= acked_seq handled).
  void restore(int32_t actor, int64_t epoch, int64_t acked_seq);

  // One entry per actor, for its newest epoch.
  std::vector<Ack> acks() const;
  // Streams whose ack moved since the last call (for persisting them).
  std::vector<Ack> take_changed();
  // Gauge: seqs below the highest handled one of each newest epoch that are not handled yet.
  int64_t missing() const;
  // Counter: total seqs skipped when a seq arrived beyond highest+1 (holes opened, incl. reorder).
  uint64_t gap_seqs() const { return gap_seqs_; }

 private:
  struct Stream {
    int64_t acked = -1;
    int64_t highest = -1;
    std::set<int64_t> above;  // handled seqs > acked + 1
    bool changed = false;
  };
  std::map<std::pair<int32_t, int64_t>, Stream> streams_;
  std::map<int32_t, int64_t> newest_epoch_;
  uint64_t gap_seqs_ = 0;
};

}  // namespace lane::replay
