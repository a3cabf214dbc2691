// Wire format of one replay batch (LANE_BATCH payload, before chunking): tuples
// (o, a, o', r, r_dense, terminal, truncated, is_demo, importance weight) with their ids and keys,
// either single tuples (seq_len 1) or windows of seq_len consecutive tuples of one episode.
// Plain value type; encode/decode are pure functions, thread-safe. Little-endian (x86/ARM hosts).
#pragma once

#include <cstddef>
#include <cstdint>
#include <stdexcept>
#include <vector>

namespace lane {

struct BatchFormatError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct Batch {
  int64_t request_id = 0;
  int8_t mode = 0;                // batch_request_t::MODE_*
  float demo_fraction = 0;        // fraction the replay applied (demo_count(B, p_d) demo tuples)
  int64_t bonus_version = -1;     // newest embedder model version among this batch's bonuses
  bool scan_end = false;          // scan mode: no tuple after the last one
  int64_t store_tuples = 0;       // tuples held by the replay when it served the batch
  int32_t n_cameras = 0, height = 0, width = 0;  // images: n_cameras x H x W x 3, HWC uint8
  int32_t action_dim = 0, proprio_dim = 0;
  // Tuples per window. 1: independent tuples. L >= 2: size() / L windows, window-major (element
  // j of window w at index w * L + j): consecutive steps of one (actor, episode), all demo or all
  // online, terminal/truncated only on the last element, o of element j+1 = o' of element j.
  // A window's importance weight (on each of its elements) is that of the tuple the sampler drew;
  // its PER priority lives on its first tuple (ids[w * L]).
  int32_t seq_len = 1;

  // Per tuple i (size() entries; arrays of dims are row-major, tuple-major).
  std::vector<int64_t> ids;         // tuple id = records.id of the reached observation o'
  std::vector<int32_t> actor_id;    // key of o' (actor_id, episode_id, step)
  std::vector<int64_t> episode_id;
  std::vector<int32_t> step;
  std::vector<uint8_t> obs;         // o,  size() * image_bytes()
  std::vector<uint8_t> next_obs;    // o', size() * image_bytes()
  std::vector<float> proprio;       // o,  size() * proprio_dim
  std::vector<float> next_proprio;  // o', size() * proprio_dim
  std::vector<float> actions;       // size() * action_dim
  std::vector<float> reward;        // raw r
  std::vector<float> bonus;         // exploration bonus alpha^(T-t) r_e (0 when none yet)
  std::vector<float> reward_dense;  // r + bonus (what the critic's target uses)
  std::vector<uint8_t> terminal;    // goal reached: no bootstrap
  std::vector<uint8_t> truncated;   // time limit: bootstrap
  std::vector<uint8_t> is_demo;
  std::vector<float> weights;       // importance-sampling weights (1 for uniform / scan)

  size_t size() const { return ids.size(); }  // tuples (windows x seq_len)
  size_t windows() const { return seq_len > 0 ? size() / size_t(seq_len) : size(); }
  size_t image_bytes() const { return size_t(n_cameras) * height * width * 3; }
  // Resizes every per-tuple array for n tuples with the current dims.
  void resize(size_t n);
  // Demo tuples (seq_len 1) or demo windows (seq_len >= 2: windows whose tuples are demos; the
  // replay serves demo_count(B, p_d) of B windows as demo windows).
  int demo_count() const;
};

std::vector<uint8_t> encode_batch(const Batch& b);
// The same into `out`, reusing its capacity (a service encoding batch after batch).
void encode_batch(const Batch& b, std::vector<uint8_t>& out);
// The same into encoded_batch_size(b) bytes at `out` (a shared-memory slot, core/bus/shm_slots.h).
size_t encoded_batch_size(const Batch& b);
void encode_batch(const Batch& b, uint8_t* out);
// Throws BatchFormatError on anything inconsistent (bad magic, sizes, truncation; for windows:
// size() not a multiple of seq_len, keys not consecutive steps of one episode, an episode end
// before the last element, demo and online tuples mixed, a window in a scan mode).
Batch decode_batch(const uint8_t* data, size_t size);
inline Batch decode_batch(const std::vector<uint8_t>& v) { return decode_batch(v.data(), v.size()); }

}  // namespace lane
