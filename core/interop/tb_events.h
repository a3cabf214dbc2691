// TensorBoard event files: scalars as `Event` protobufs (wall_time, step, Summary.Value{tag,
// simple_value}) in TFRecord framing (uint64 length, masked CRC-32C of the length, data, masked
// CRC-32C of the data; little-endian), the format `tensorboard --logdir` and wandb's TensorBoard
// sync read. Written with core/interop/protobuf_writer.h (three small messages), read
// back by read_tb_scalars for tests and tools. A writer is not thread-safe.
#pragma once

#include <cstdint>
#include <cstdio>
#include <stdexcept>
#include <string>
#include <vector>

namespace lane {

// CRC-32C (Castagnoli, reflected 0x82F63B78), and TFRecord's mask of it.
uint32_t crc32c(const void* data, size_t n);
uint32_t masked_crc32c(const void* data, size_t n);

struct TbScalar {
  std::string tag;
  int64_t step = 0;
  double wall_time = 0;  // s since the epoch
  float value = 0;
};

class TbError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class TbEventWriter {
 public:
  // Creates `dir` (and parents) and a new file events.out.tfevents.<unix s>.<host> in it,
  // starting with the file_version event. Throws TbError if it cannot.
  explicit TbEventWriter(const std::string& dir);
  ~TbEventWriter();
  TbEventWriter(const TbEventWriter&) = delete;
  TbEventWriter& operator=(const TbEventWriter&) = delete;

  // Non-finite values and values beyond float's range are skipped. wall_time < 0: now.
  void add_scalar(const std::string& tag, double value, int64_t step, double wall_time = -1);
  void flush();
  const std::string& path() const { return path_; }

 private:
  void write_record(const std::string& data);
  std::string path_;
  std::FILE* f_ = nullptr;
};

// The protobuf bytes of one scalar Event (what the writer frames; exposed for tests).
std::string encode_scalar_event(const TbScalar& s);

// Every scalar of an event file, in order. Throws TbError naming the offset of a truncated
// record, a CRC mismatch or a malformed Event.
std::vector<TbScalar> read_tb_scalars(const std::string& path, std::string* file_version = nullptr);

}  // namespace lane
