#include "core/bus/shm_slots.h"

#include <fcntl.h>
#include <sodium.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstring>
#include <utility>

namespace lane {

namespace {

constexpr const char* kPrefix = "/lane-batch-";
constexpr size_t kHexDigits = 32;
constexpr uint64_t kMagic = 0x31534c53454e414cull;  // "LANESLS1"
constexpr size_t kPage = 4096;
constexpr size_t kSegmentHeader = kPage;  // SegmentHeader, padded to a page
constexpr size_t kSlotHeader = 64;        // SlotHeader, padded to a cache line

struct SegmentHeader {
  uint64_t magic;
  uint64_t slots;
  uint64_t slot_bytes;  // header + payload capacity, a multiple of kPage
};

struct SlotHeader {
  std::atomic<uint64_t> seq;  // odd while a payload is being written
  std::atomic<int64_t> request_id;
  std::atomic<uint64_t> size;
};
static_assert(std::atomic<uint64_t>::is_always_lock_free, "seqlock in shared memory needs lock-free atomics");
static_assert(sizeof(SlotHeader) <= kSlotHeader);

size_t round_up(size_t n, size_t to) { return (n + to - 1) / to * to; }

std::string errno_text(const char* what) { return std::string(what) + ": " + std::strerror(errno); }

}  // namespace

bool is_shm_slots_name(const std::string& name) {
  const size_t p = std::strlen(kPrefix);
  if (name.size() != p + kHexDigits || name.compare(0, p, kPrefix) != 0) return false;
  for (size_t i = p; i < name.size(); ++i) {
    const char c = name[i];
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  }
  return true;
}

ShmSlots ShmSlots::create(int slots, size_t payload_capacity) {
  if (slots < 1 || slots > kMaxSlots) throw ShmError("shm slots: " + std::to_string(slots) + " slots out of range");
  const size_t slot_bytes = round_up(kSlotHeader + payload_capacity, kPage);
  if (payload_capacity == 0 || slot_bytes > (kMaxBytes - kSegmentHeader) / size_t(slots))
    throw ShmError("shm slots: " + std::to_string(payload_capacity) + " bytes per slot out of range");
  if (sodium_init() < 0) throw ShmError("shm slots: libsodium failed to initialise");
  unsigned char r[kHexDigits / 2];
  randombytes_buf(r, sizeof r);
  char hex[kHexDigits + 1];
  sodium_bin2hex(hex, sizeof hex, r, sizeof r);
  ShmSlots s;
  s.name_ = std::string(kPrefix) + hex;
  const int fd = shm_open(s.name_.c_str(), O_RDWR | O_CREAT | O_EXCL | O_NOFOLLOW | O_CLOEXEC, 0600);
  if (fd < 0) throw ShmError(errno_text(("shm slots: cannot create " + s.name_).c_str()));
  s.owner_ = s.linked_ = true;
  s.bytes_ = kSegmentHeader + size_t(slots) * slot_bytes;
  // fchmod: the umask may have left fewer permissions, and open() checks for exactly 0600.
  // posix_fallocate, not a sparse ftruncate: every page exists now, so a full /dev/shm is an
  // error here (the caller takes the bus) instead of a SIGBUS when the replay writes a slot.
  int falloc = 0;
  if (fchmod(fd, 0600) != 0 || (falloc = posix_fallocate(fd, 0, off_t(s.bytes_))) != 0) {
    if (falloc != 0) errno = falloc;
    const std::string e = errno_text(("shm slots: cannot size " + s.name_).c_str());
    close(fd);
    throw ShmError(e);
  }
  void* m = mmap(nullptr, s.bytes_, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  if (m == MAP_FAILED) throw ShmError(errno_text(("shm slots: cannot map " + s.name_).c_str()));
  s.base_ = static_cast<uint8_t*>(m);
  s.slots_ = slots;
  s.slot_bytes_ = slot_bytes;
  s.capacity_ = slot_bytes - kSlotHeader;
  auto* h = reinterpret_cast<SegmentHeader*>(s.base_);  // the rest is zero: every slot empty, seq 0
  h->slots = uint64_t(slots);
  h->slot_bytes = slot_bytes;
  std::atomic_thread_fence(std::memory_order_release);
  h->magic = kMagic;
  return s;
}

std::optional<ShmSlots> ShmSlots::open(const std::string& name, std::string* err) {
  auto fail = [&](std::string why) -> std::optional<ShmSlots> {
    if (err) *err = std::move(why);
    return std::nullopt;
  };
  if (!is_shm_slots_name(name)) return fail("not a batch segment name");
  const int fd = shm_open(name.c_str(), O_RDWR | O_NOFOLLOW | O_CLOEXEC, 0);
  if (fd < 0) return fail(errno_text("cannot open"));
  struct stat st {};
  if (fstat(fd, &st) != 0) {
    close(fd);
    return fail(errno_text("cannot stat"));
  }
  if (!S_ISREG(st.st_mode) || st.st_uid != geteuid() || (st.st_mode & 0777) != 0600) {
    close(fd);
    return fail("not a regular file of this user with mode 0600");
  }
  const size_t bytes = size_t(st.st_size);
  if (st.st_size < off_t(kSegmentHeader + kPage) || bytes > kMaxBytes) {
    close(fd);
    return fail("size " + std::to_string(st.st_size) + " out of range");
  }
  void* m = mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  close(fd);
  if (m == MAP_FAILED) return fail(errno_text("cannot map"));
  ShmSlots s;
  s.name_ = name;
  s.base_ = static_cast<uint8_t*>(m);
  s.bytes_ = bytes;
  const auto* h = reinterpret_cast<const SegmentHeader*>(s.base_);
  const uint64_t magic = h->magic;
  std::atomic_thread_fence(std::memory_order_acquire);
  const uint64_t n = h->slots, sb = h->slot_bytes;
  if (magic != kMagic || n < 1 || n > uint64_t(kMaxSlots) || sb < kSlotHeader + 1 || sb % kPage != 0 ||
      sb > (bytes - kSegmentHeader) / n)
    return fail("header does not match the segment");  // s unmaps
  s.slots_ = int(n);
  s.slot_bytes_ = size_t(sb);
  s.capacity_ = size_t(sb) - kSlotHeader;
  return s;
}

ShmSlots::ShmSlots(ShmSlots&& o) noexcept { *this = std::move(o); }

ShmSlots& ShmSlots::operator=(ShmSlots&& o) noexcept {
  if (this != &o) {
    release();
    name_ = std::move(o.name_);
    base_ = std::exchange(o.base_, nullptr);
    bytes_ = std::exchange(o.bytes_, 0);
    slots_ = std::exchange(o.slots_, 0);
    slot_bytes_ = o.slot_bytes_;
    capacity_ = o.capacity_;
    owner_ = std::exchange(o.owner_, false);
    linked_ = std::exchange(o.linked_, false);
  }
  return *this;
}

ShmSlots::~ShmSlots() { release(); }

void ShmSlots::release() {
  if (owner_ && linked_) unlink();
  if (base_) munmap(base_, bytes_);
  base_ = nullptr;
}

void ShmSlots::unlink() {
  if (owner_ && linked_) shm_unlink(name_.c_str());
  linked_ = false;
}

uint8_t* ShmSlots::payload(int slot) const { return base_ + kSegmentHeader + size_t(slot) * slot_bytes_ + kSlotHeader; }

static SlotHeader* slot_header(uint8_t* payload) { return reinterpret_cast<SlotHeader*>(payload - kSlotHeader); }

void ShmSlots::begin_write(int slot) {
  SlotHeader* h = slot_header(payload(slot));
  const uint64_t s = h->seq.load(std::memory_order_relaxed);
  h->seq.store(s | 1, std::memory_order_relaxed);
  std::atomic_thread_fence(std::memory_order_release);  // odd before any payload byte
}

void ShmSlots::end_write(int slot, int64_t request_id, size_t size) {
  SlotHeader* h = slot_header(payload(slot));
  h->request_id.store(request_id, std::memory_order_relaxed);
  h->size.store(size, std::memory_order_relaxed);
  h->seq.store((h->seq.load(std::memory_order_relaxed) | 1) + 1, std::memory_order_release);
}

bool ShmSlots::holds(int slot, int64_t request_id) const {
  if (slot < 0 || slot >= slots_) return false;
  const SlotHeader* h = slot_header(payload(slot));
  const uint64_t s = h->seq.load(std::memory_order_acquire);
  return s != 0 && (s & 1) == 0 && h->request_id.load(std::memory_order_relaxed) == request_id &&
         h->size.load(std::memory_order_relaxed) <= capacity_;
}

bool ShmSlots::begin_read(int slot, int64_t request_id, uint64_t* seq, size_t* size) const {
  if (slot < 0 || slot >= slots_) return false;
  const SlotHeader* h = slot_header(payload(slot));
  *seq = h->seq.load(std::memory_order_acquire);
  const uint64_t n = h->size.load(std::memory_order_relaxed);
  if (*seq == 0 || (*seq & 1) != 0 || h->request_id.load(std::memory_order_relaxed) != request_id || n > capacity_)
    return false;
  *size = size_t(n);
  return true;
}

bool ShmSlots::end_read(int slot, uint64_t seq) const {
  std::atomic_thread_fence(std::memory_order_acquire);  // every payload read before the re-check
  return slot_header(payload(slot))->seq.load(std::memory_order_relaxed) == seq;
}

}  // namespace lane
