#include "core/bus/batch_codec.h"

#include <cstring>
#include <string>

#include "lane/batch_request_t.hpp"

namespace lane {

namespace {

constexpr uint32_t kMagic = 0x3142414cu;  // "LAB1"
constexpr uint32_t kVersion = 2;  // 2: seq_len (windows of consecutive tuples)
constexpr uint64_t kMaxTuples = 1u << 20;
constexpr int32_t kMaxSeqLen = 1 << 16;  // the codec's bound; the replay serves at most 64

// Windows (seq_len >= 2) hold what the replay promises; anything else is a corrupt payload.
void check_windows(const Batch& b) {
  const size_t L = size_t(b.seq_len);
  if (L < 2) return;
  if (b.mode != batch_request_t::MODE_UNIFORM && b.mode != batch_request_t::MODE_PRIORITIZED)
    throw BatchFormatError("batch: windows in scan mode " + std::to_string(b.mode));
  for (size_t w = 0; w < b.size() / L; ++w) {
    for (size_t j = 1; j < L; ++j) {
      const size_t i = w * L + j;
      if (b.actor_id[i] != b.actor_id[i - 1] || b.episode_id[i] != b.episode_id[i - 1] ||
          int64_t(b.step[i]) != int64_t(b.step[i - 1]) + 1)
        throw BatchFormatError("batch: window " + std::to_string(w) + " is not consecutive steps of one episode");
      if (b.terminal[i - 1] || b.truncated[i - 1])
        throw BatchFormatError("batch: window " + std::to_string(w) + " goes on after its episode ended");
      if ((b.is_demo[i] != 0) != (b.is_demo[i - 1] != 0))
        throw BatchFormatError("batch: window " + std::to_string(w) + " mixes demo and online tuples");
    }
  }
}

// Writes into memory the caller sized with encoded_batch_size (a vector or a shared-memory slot).
class Writer {
 public:
  explicit Writer(uint8_t* out) : p_(out) {}
  template <class T>
  void put(T v) {
    raw(&v, sizeof v);
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    put<uint64_t>(v.size());
    raw(v.data(), v.size() * sizeof(T));
  }
  void raw(const void* p, size_t n) {
    if (n) std::memcpy(p_, p, n);
    p_ += n;
  }

 private:
  uint8_t* p_;
};

// The encoding, field by field, for a writer (Writer) or a byte counter (Counter).
template <class W>
void write_batch(const Batch& b, W& w) {
  w.put(kMagic);
  w.put(kVersion);
  w.put(b.request_id);
  w.put(b.mode);
  w.put(b.demo_fraction);
  w.put(b.bonus_version);
  w.put(uint8_t(b.scan_end));
  w.put(b.store_tuples);
  w.put(b.n_cameras);
  w.put(b.height);
  w.put(b.width);
  w.put(b.action_dim);
  w.put(b.proprio_dim);
  w.put(b.seq_len);
  w.put(uint64_t(b.size()));
  w.vec(b.ids);
  w.vec(b.actor_id);
  w.vec(b.episode_id);
  w.vec(b.step);
  w.vec(b.obs);
  w.vec(b.next_obs);
  w.vec(b.proprio);
  w.vec(b.next_proprio);
  w.vec(b.actions);
  w.vec(b.reward);
  w.vec(b.bonus);
  w.vec(b.reward_dense);
  w.vec(b.terminal);
  w.vec(b.truncated);
  w.vec(b.is_demo);
  w.vec(b.weights);
}

struct Counter {
  size_t n = 0;
  template <class T>
  void put(T) {
    n += sizeof(T);
  }
  template <class T>
  void vec(const std::vector<T>& v) {
    n += sizeof(uint64_t) + v.size() * sizeof(T);
  }
};

class Reader {
 public:
  Reader(const uint8_t* p, size_t n) : p_(p), n_(n) {}
  template <class T>
  T get() {
    T v;
    raw(&v, sizeof v);
    return v;
  }
  // Reads a length-prefixed array that must hold exactly `expect` elements.
  template <class T>
  void vec(std::vector<T>& v, uint64_t expect, const char* what) {
    uint64_t n = get<uint64_t>();
    if (n != expect)
      throw BatchFormatError(std::string("batch: ") + what + " has " + std::to_string(n) + " elements, expected " +
                             std::to_string(expect));
    if (n > (n_ - at_) / sizeof(T)) throw BatchFormatError(std::string("batch: truncated in ") + what);
    if constexpr (sizeof(T) == 1) {  // images: copy without zero-filling first
      const auto* src = reinterpret_cast<const T*>(p_ + at_);
      v.assign(src, src + n);
      at_ += n;
    } else {
      v.resize(n);
      raw(v.data(), n * sizeof(T));
    }
  }
  void raw(void* dst, size_t n) {
    if (n > n_ - at_) throw BatchFormatError("batch: truncated");
    if (n) std::memcpy(dst, p_ + at_, n);
    at_ += n;
  }
  size_t left() const { return n_ - at_; }

 private:
  const uint8_t* p_;
  size_t n_;
  size_t at_ = 0;
};

}  // namespace

void Batch::resize(size_t n) {
  ids.resize(n);
  actor_id.resize(n);
  episode_id.resize(n);
  step.resize(n);
  obs.resize(n * image_bytes());
  next_obs.resize(n * image_bytes());
  proprio.resize(n * size_t(proprio_dim));
  next_proprio.resize(n * size_t(proprio_dim));
  actions.resize(n * size_t(action_dim));
  reward.resize(n);
  bonus.resize(n);
  reward_dense.resize(n);
  terminal.resize(n);
  truncated.resize(n);
  is_demo.resize(n);
  weights.resize(n, 1.0f);
}

int Batch::demo_count() const {
  const size_t L = seq_len > 1 ? size_t(seq_len) : 1;
  int c = 0;
  for (size_t i = 0; i < is_demo.size(); i += L) c += is_demo[i] != 0;  // first element of each window
  return c;
}

std::vector<uint8_t> encode_batch(const Batch& b) {
  std::vector<uint8_t> out;
  encode_batch(b, out);
  return out;
}

size_t encoded_batch_size(const Batch& b) {
  Counter c;
  write_batch(b, c);
  return c.n;
}

void encode_batch(const Batch& b, uint8_t* out) {
  Writer w(out);
  write_batch(b, w);
}

void encode_batch(const Batch& b, std::vector<uint8_t>& out) {
  out.resize(encoded_batch_size(b));  // a reused buffer of the same size is not filled again
  encode_batch(b, out.data());
}

Batch decode_batch(const uint8_t* data, size_t size) {
  Reader r(data, size);
  if (r.get<uint32_t>() != kMagic) throw BatchFormatError("batch: bad magic");
  uint32_t version = r.get<uint32_t>();
  if (version != kVersion) throw BatchFormatError("batch: unknown format version " + std::to_string(version));
  Batch b;
  b.request_id = r.get<int64_t>();
  b.mode = r.get<int8_t>();
  b.demo_fraction = r.get<float>();
  b.bonus_version = r.get<int64_t>();
  b.scan_end = r.get<uint8_t>() != 0;
  b.store_tuples = r.get<int64_t>();
  b.n_cameras = r.get<int32_t>();
  b.height = r.get<int32_t>();
  b.width = r.get<int32_t>();
  b.action_dim = r.get<int32_t>();
  b.proprio_dim = r.get<int32_t>();
  if (b.n_cameras < 0 || b.n_cameras > 16 || b.height < 0 || b.height > 4096 || b.width < 0 ||
      b.width > 4096 || b.action_dim < 0 || b.action_dim > 1024 || b.proprio_dim < 0 || b.proprio_dim > 1024)
    throw BatchFormatError("batch: dimensions out of range");
  b.seq_len = r.get<int32_t>();
  if (b.seq_len < 1 || b.seq_len > kMaxSeqLen)
    throw BatchFormatError("batch: seq_len " + std::to_string(b.seq_len) + " out of range");
  const uint64_t n = r.get<uint64_t>();
  if (n > kMaxTuples) throw BatchFormatError("batch: too many tuples");
  if (n % uint64_t(b.seq_len) != 0)
    throw BatchFormatError("batch: " + std::to_string(n) + " tuples are not windows of " + std::to_string(b.seq_len));
  const uint64_t ib = b.image_bytes();
  r.vec(b.ids, n, "ids");
  r.vec(b.actor_id, n, "actor_id");
  r.vec(b.episode_id, n, "episode_id");
  r.vec(b.step, n, "step");
  r.vec(b.obs, n * ib, "obs");
  r.vec(b.next_obs, n * ib, "next_obs");
  r.vec(b.proprio, n * b.proprio_dim, "proprio");
  r.vec(b.next_proprio, n * b.proprio_dim, "next_proprio");
  r.vec(b.actions, n * b.action_dim, "actions");
  r.vec(b.reward, n, "reward");
  r.vec(b.bonus, n, "bonus");
  r.vec(b.reward_dense, n, "reward_dense");
  r.vec(b.terminal, n, "terminal");
  r.vec(b.truncated, n, "truncated");
  r.vec(b.is_demo, n, "is_demo");
  r.vec(b.weights, n, "weights");
  if (r.left() != 0) throw BatchFormatError("batch: trailing bytes");
  check_windows(b);
  return b;
}

}  // namespace lane
