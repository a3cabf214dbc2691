// Same-host batch slots in POSIX shared memory (issue 27): the client of the replay's batch
// service (the learner) makes a segment in /dev/shm (a random name, O_EXCL, mode 0600), names it
// and one of its slots in each batch request, and the replay writes the encoded batch into that
// slot; the bus then carries only the authenticated notice (batch_chunk_t.in_shm), not megabytes
// of chunks, each one sealed, copied by the kernel into every subscriber and opened again.
//
// Trust: only processes of this user can open the segment (the replay refuses a name create()
// does not make and an object that is not a regular file of its own user with mode 0600), and
// those can read the bus key anyway; what a slot holds is decoded as hostile all the same.
//
// Each slot is a seqlock: the writer makes its sequence odd, writes the payload, its request id
// and size, then makes the sequence even; a reader that saw an even sequence and the request id
// it expects before reading, and the same sequence after, read one whole payload of that request.
// So a late write for an abandoned request into a slot already given to another never reaches a
// decoded batch. Not thread-safe (one writer process, one reader process per segment).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>

namespace lane {

struct ShmError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

class ShmSlots {
 public:
  static constexpr int kMaxSlots = 64;
  static constexpr size_t kMaxBytes = size_t(4) << 30;  // one segment, header and slots

  // Client: a new segment of `slots` slots, each holding a payload of up to `payload_capacity`
  // bytes. Throws ShmError (with the reason) when it cannot be made.
  static ShmSlots create(int slots, size_t payload_capacity);
  // Replay: maps the segment `name`; nullopt and a one-line *err when name is not one create()
  // makes, the object is missing (e.g. the client is on another host), is not a regular file of
  // this user with mode 0600, or its header does not match its size.
  static std::optional<ShmSlots> open(const std::string& name, std::string* err);

  ShmSlots(ShmSlots&& o) noexcept;
  ShmSlots& operator=(ShmSlots&& o) noexcept;
  ShmSlots(const ShmSlots&) = delete;
  ShmSlots& operator=(const ShmSlots&) = delete;
  ~ShmSlots();  // unmaps; the creator also removes the name if it still exists

  const std::string& name() const { return name_; }
  int slots() const { return slots_; }
  size_t capacity() const { return capacity_; }  // payload bytes per slot
  // Creator: removes the name (both mappings stay valid), once the replay has mapped it: no
  // segment outlives a client killed later.
  void unlink();
  bool linked() const { return linked_; }

  // Writer: the payload of `size` bytes, written by fill(uint8_t* dst), into `slot` for
  // request_id. False (nothing written) when slot is out of range or size exceeds capacity().
  template <class F>
  bool write(int slot, int64_t request_id, size_t size, F&& fill) {
    if (slot < 0 || slot >= slots_ || size > capacity_) return false;
    begin_write(slot);
    fill(payload(slot));
    end_write(slot, request_id, size);
    return true;
  }
  // True when `slot` holds a whole payload of request_id (a re-request whose bytes are in place).
  bool holds(int slot, int64_t request_id) const;
  // Reader: read(const uint8_t* data, size_t size) on the payload when `slot` holds request_id;
  // true only when the slot held it, unchanged, throughout (read's results are discarded otherwise).
  template <class F>
  bool read(int slot, int64_t request_id, F&& read_fn) const {
    uint64_t seq = 0;
    size_t size = 0;
    if (!begin_read(slot, request_id, &seq, &size)) return false;
    read_fn(static_cast<const uint8_t*>(payload(slot)), size);
    return end_read(slot, seq);
  }

 private:
  ShmSlots() = default;
  uint8_t* payload(int slot) const;
  void begin_write(int slot);
  void end_write(int slot, int64_t request_id, size_t size);
  bool begin_read(int slot, int64_t request_id, uint64_t* seq, size_t* size) const;
  bool end_read(int slot, uint64_t seq) const;
  void release();

  std::string name_;
  uint8_t* base_ = nullptr;
  size_t bytes_ = 0;
  int slots_ = 0;
  size_t slot_bytes_ = 0, capacity_ = 0;
  bool owner_ = false, linked_ = false;
};

// True for the names ShmSlots::create makes ("/lane-batch-" and 32 lowercase hex digits).
bool is_shm_slots_name(const std::string& name);

}  // namespace lane
