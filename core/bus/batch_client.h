// Client side of the replay's batch service (learner, embedder): sends LANE_BATCH_REQ, keeps
// `prefetch` requests in flight so a batch is ready before it is needed, reassembles LANE_BATCH
// chunks by request id, re-requests missing chunks (and whole requests that got no answer), and
// publishes PER priority updates on LANE_PRIORITY. Borrows the Node (which must outlive it and
// stay at the same address); not thread-safe: call it from the thread that spins that Node.
#pragma once

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "core/bus/batch_codec.h"
#include "core/bus/chunking.h"
#include "core/bus/node.h"
#include "core/bus/shm_slots.h"
#include "lane/batch_chunk_t.hpp"
#include "lane/batch_request_t.hpp"

namespace lane {

struct BatchClientOptions {
  std::string client = "learner";  // reply stream name; unique per client process
  int batch_size = 128;            // tuples, or windows when seq_len >= 2
  int8_t mode = batch_request_t::MODE_UNIFORM;
  // 1: single tuples. 2..batch_request_t::MAX_SEQ_LEN: windows of seq_len consecutive tuples
  // (batch_size * seq_len tuples, at most the replay's replay.max_batch). A batch whose seq_len
  // is not the requested one counts as a bad payload. Scans are always single tuples.
  int seq_len = 1;
  float demo_fraction = -1;        // < 0: the replay's configured / annealed fraction
  int prefetch = 2;                // batch requests kept in flight or ready
  double chunk_timeout_s = 0.1;    // partial batch silent this long -> re-request missing chunks
  double request_timeout_s = 0.5;  // no chunk at all this long -> re-send the request
  int max_retries = 30;            // then the request is abandoned (counted) and replaced
  // Batches (not scans) from a replay on this host through shared memory (core/bus/shm_slots.h):
  // after the first batch over the bus, a segment of `prefetch` slots sized for it is made and
  // each request names a slot; a replay on another host answers over the bus, and the segment
  // is dropped (a new one tried after shm_retry_s).
  bool shared_memory = false;
  double shm_retry_s = 30;
};

struct BatchClientStats {
  uint64_t requests = 0;        // distinct requests sent
  uint64_t rerequests = 0;      // missing-chunk re-requests
  uint64_t request_resends = 0; // whole-request re-sends
  uint64_t chunks = 0;          // chunks accepted
  uint64_t completed = 0;
  uint64_t abandoned = 0;
  uint64_t bad_payloads = 0;    // reassembled but undecodable (or not the requested seq_len), or inconsistent chunks
  uint64_t shm_batches = 0;     // completed through a shared-memory slot
  uint64_t shm_fallbacks = 0;   // requests that named a slot but were answered over the bus
  uint64_t shm_torn = 0;        // notices whose slot did not hold the request (left pending)
};

class BatchClient {
 public:
  // first_request_id should differ between runs (default: wall clock us) so a restarted client
  // never collides with ids the replay still remembers.
  BatchClient(Node& node, BatchClientOptions o, int64_t first_request_id = -1);
  ~BatchClient();  // unsubscribes: a short-lived client (the embedder's scan) leaves no handler
  BatchClient(const BatchClient&) = delete;
  BatchClient& operator=(const BatchClient&) = delete;

  // Tops up prefetch and handles timeouts. Cheap; call every loop iteration.
  void poll(double now_s);
  void poll();
  // The oldest complete batch, if any (never blocks).
  std::optional<Batch> try_take();
  // Spins the node until a batch is ready; nullopt after timeout_s.
  std::optional<Batch> take(double timeout_s);
  // Scan mode: up to max_tuples tuples with id > after_id, in id order (not prefetched).
  // Page through everything with after_id = last id of the previous page until scan_end.
  std::optional<Batch> scan(int64_t after_id, int max_tuples, double timeout_s);
  // Keys only (no images): the tuples with id > after_id whose bonus is older than bonus_below
  // (or missing), in id order, at most max_tuples; page through like scan().
  std::optional<Batch> scan_stale(int64_t after_id, int max_tuples, int64_t bonus_below, double timeout_s);
  // Non-blocking scan: send the request (re-sent by poll() as needed), later take its page.
  int64_t request_scan(int64_t after_id, int max_tuples);
  std::optional<Batch> take_scan(int64_t request_id);
  // PER: new priorities |TD error| for the given tuple ids (best effort, one message). For
  // windows, send the window's priority for each of its tuples (docs/REPLAY.md, windows).
  void update_priorities(const std::vector<int64_t>& tuple_ids, const std::vector<float>& priorities);

  // Takes effect for requests sent from now on (e.g. an annealed demo fraction).
  void set_demo_fraction(float f) { o_.demo_fraction = f; }
  void set_mode(int8_t m) { o_.mode = m; }
  void set_seq_len(int l) { o_.seq_len = l; }
  const BatchClientOptions& options() const { return o_; }
  const BatchClientStats& stats() const { return stats_; }
  size_t in_flight() const { return pending_.size(); }
  size_t ready() const { return done_.size(); }
  // The shared-memory segment batch requests name now (nullptr: over the bus).
  const ShmSlots* shared_memory() const { return shm_ ? &*shm_ : nullptr; }

 private:
  struct Pending {
    batch_request_t req;  // as first sent (n_missing = 0)
    bool scan = false;
    int32_t seq_len = 1;  // what the decoded batch must say
    double sent_s = 0;
    double last_chunk_s = -1;  // < 0: nothing received yet
    int retries = 0;
    int slot = -1;  // slot of shm_ named in req (-1: over the bus)
  };
  // scan_mode < 0: a batch in the configured mode.
  int64_t send_new(int8_t scan_mode, int64_t scan_after, int64_t bonus_below, int size, double now_s);
  std::optional<Batch> wait_scan(int64_t request_id, double timeout_s);
  void on_chunk(const batch_chunk_t& c);
  void on_shm_notice(const batch_chunk_t& c, Pending& p);
  // The payload as a batch of the request's seq_len, or nullopt.
  static std::optional<Batch> decode_checked(const Pending& p, const uint8_t* data, size_t size);
  // Stores a finished request's batch (its payload `size` bytes), or counts a bad payload and
  // leaves the request pending, re-sent on timeout (false).
  bool complete(int64_t id, Pending& p, std::optional<Batch> b, size_t size, double now_s);
  // A free slot of shm_ (making the segment when due), or -1.
  int take_slot(double now_s);
  void drop_shm(double retry_in_s);

  Node& node_;
  int subscription_ = 0;
  BatchClientOptions o_;
  int64_t next_id_;
  std::map<int64_t, Pending> pending_;
  std::map<int64_t, Batch> done_;       // batch mode, by request id
  std::map<int64_t, Batch> scan_done_;  // scan mode
  Reassembler reasm_;
  BatchClientStats stats_;
  std::optional<ShmSlots> shm_;
  size_t largest_payload_ = 0;  // of the batches so far: what a slot must hold
  double shm_retry_at_s_ = 0;
};

}  // namespace lane
