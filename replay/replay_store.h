// The replay's store: validates and dedups incoming step records, commits them to SQLite in
// batched transactions (RecordDb `records` + the replay tables of docs/STORAGE.md), then updates
// the in-memory TupleIndex and the ack state, applies FIFO capacity, bonuses and PER priorities,
// and builds batches. Restart = construct on the same file. Owns its database; not thread-safe
// (the service loop owns it). Storage errors throw StorageError (the service then exits; nothing
// uncommitted was acked).
#pragma once

#include <cstdint>
#include <map>
#include <set>
#include <memory>
#include <random>
#include <string>
#include <unordered_set>
#include <utility>
#include <vector>

#include "core/bus/batch_codec.h"
#include "core/store/record_db.h"
#include "lane/batch_request_t.hpp"
#include "lane/bonus_t.hpp"
#include "lane/priority_update_t.hpp"
#include "lane/transition_t.hpp"
#include "replay/options.h"
#include "replay/seq_tracker.h"
#include "replay/tuple_index.h"
#include "replay/validate.h"

namespace lane::replay {

struct StoreCounters {
  uint64_t received = 0;          // records submitted
  uint64_t committed = 0;         // records stored
  uint64_t duplicates = 0;        // already stored / already handled seq
  uint64_t rejected_image = 0, rejected_non_finite = 0, rejected_action = 0, rejected_proprio = 0,
           rejected_key = 0, rejected_stale_epoch = 0;
  uint64_t commits = 0;
  uint64_t evicted_tuples = 0, deleted_records = 0;
  uint64_t bonuses_applied = 0, bonuses_stale = 0, bonuses_dropped = 0;
  uint64_t priority_updates = 0, priority_unknown = 0;
  uint64_t demos_imported = 0;
  uint64_t batches_built = 0, scans_built = 0;
  uint64_t window_batches_built = 0;  // batches of windows (seq_len >= 2), also in batches_built
  uint64_t window_redraws = 0;        // draws around which no window fitted (drawn again)
  uint64_t windows_missing = 0;       // windows left out of a batch after every redraw failed
  uint64_t rejected() const {
    return rejected_image + rejected_non_finite + rejected_action + rejected_proprio + rejected_key +
           rejected_stale_epoch;
  }
};

class ReplayStore {
 public:
  static constexpr int kSchemaVersion = 1;
  enum class Submit { kQueued, kDuplicate, kRejected, kStale };

  explicit ReplayStore(const ReplayOptions& o);

  // Takes one decoded record; nothing is durable (or acked) before commit().
  Submit submit(transition_t r);
  size_t queued() const { return queue_.size(); }
  // Whether the loop should commit now (size or age of the queue, dirty bonuses/priorities).
  bool should_commit(double now_s) const;
  // Writes everything queued in one transaction, then updates index and acks.
  void commit();
  // Copies the records of a demo file (RecordDb format) as demos; returns records imported.
  int64_t import_demos(const std::string& path);

  // Acks (newest epoch per actor) covering only committed records.
  std::vector<SeqTracker::Ack> acks() const { return tracker_.acks(); }
  const SeqTracker& tracker() const { return tracker_; }

  void apply_bonus(const bonus_t& m);
  void apply_priorities(const priority_update_t& m);

  // Builds the batch a request asks for: single tuples, or (seq_len >= 2) windows of seq_len
  // consecutive tuples (sampler.h). False (and *err) for an invalid request: size outside
  // [1, max_batch], an unknown mode, seq_len outside [0, MAX_SEQ_LEN], seq_len >= 2 with a scan
  // mode, or size * seq_len > max_batch.
  bool build_batch(const batch_request_t& req, Batch* out, std::string* err);
  // p_d used when a request leaves it to the replay (< 0): annealed or fixed.
  double current_demo_fraction() const;

  const StoreCounters& counters() const { return c_; }
  const TupleIndex& index() const { return index_; }
  const RecordShape& shape() const { return shape_; }
  int64_t online_ingested() const { return online_ingested_; }
  // Online transitions stitched from one actor id's records, over the whole run (every epoch;
  // durable in replay_meta as online_steps_actor_<id>): where a restarted actor resumes its
  // share of the run's step budget.
  int64_t online_ingested(int32_t actor_id) const {
    auto it = online_by_actor_.find(actor_id);
    return it == online_by_actor_.end() ? 0 : it->second;
  }
  RecordDb& records() { return rdb_; }
  const ReplayOptions& options() const { return o_; }

 private:
  struct Mark {
    int32_t actor;
    int64_t epoch;
    int64_t seq;
  };
  void create_tables();
  void load();
  static RecordMeta meta_of(const transition_t& r);
  void index_record(int64_t id, RecordMeta meta, std::vector<int64_t>* created);
  void evict_and_delete();
  void flush_dirty();
  struct ObsReaders {
    BlobReader images, proprio;
  };
  void load_obs(ObsReaders& r, int64_t record_id, uint8_t* images, float* proprio);

  ReplayOptions o_;
  RecordDb rdb_;
  TupleIndex index_;
  SeqTracker tracker_;
  RecordShape shape_;
  StoreCounters c_;
  std::mt19937_64 rng_;

  std::vector<transition_t> queue_;
  std::unordered_set<RecordKey, RecordKeyHash> queued_keys_;
  std::vector<Mark> marks_;           // handled seqs without a stored record (rejected, dups)
  double queue_since_s_ = 0;
  std::unordered_map<RecordKey, std::pair<float, int64_t>, RecordKeyHash> pending_bonus_;
  std::unordered_set<int64_t> dirty_bonus_;  // record ids
  std::unordered_set<int64_t> dirty_prio_;   // tuple ids
  double dirty_since_s_ = -1;
  int64_t online_ingested_ = 0;
  std::map<int32_t, int64_t> online_by_actor_;
  std::set<int32_t> dirty_actor_counts_;

  std::unique_ptr<Stmt> del_record_, del_bonus_, del_prio_, put_bonus_, put_prio_, put_ack_, put_meta_;
};

}  // namespace lane::replay
