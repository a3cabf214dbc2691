#include "core/interop/mp4_faststart.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <stdexcept>

namespace lane {
namespace {

struct Box {
  uint64_t start = 0, size = 0, header = 0;
  std::string type;
};

uint64_t be(const std::vector<uint8_t>& b, uint64_t at, int n) {
  uint64_t v = 0;
  for (int i = 0; i < n; ++i) v = (v << 8) | b[at + i];
  return v;
}

void put_be(std::vector<uint8_t>* b, uint64_t at, uint64_t v, int n) {
  for (int i = n - 1; i >= 0; --i, v >>= 8) (*b)[at + i] = static_cast<uint8_t>(v & 0xff);
}

// The boxes in [begin, end) of `b`, each within it.
std::vector<Box> boxes(const std::vector<uint8_t>& b, uint64_t begin, uint64_t end) {
  std::vector<Box> out;
  for (uint64_t at = begin; at < end;) {
    if (end - at < 8) throw std::runtime_error("a box header past its parent's end");
    Box x;
    x.start = at;
    x.size = be(b, at, 4);
    x.type.assign(reinterpret_cast<const char*>(b.data() + at + 4), 4);
    x.header = 8;
    if (x.size == 1) {
      if (end - at < 16) throw std::runtime_error("a 64-bit box size past its parent's end");
      x.size = be(b, at + 8, 8);
      x.header = 16;
    } else if (x.size == 0) {
      x.size = end - at;  // to the end of its parent
    }
    if (x.size < x.header || x.size > end - at) throw std::runtime_error("box '" + x.type + "' past its parent's end");
    out.push_back(x);
    at += x.size;
  }
  return out;
}

// Every stco / co64 table in the box tree under moov: (position of the first entry, count, width).
void chunk_tables(const std::vector<uint8_t>& b, const Box& parent, std::vector<Box>* tables) {
  for (const Box& x : boxes(b, parent.start + parent.header, parent.start + parent.size)) {
    if (x.type == "trak" || x.type == "mdia" || x.type == "minf" || x.type == "stbl") {
      chunk_tables(b, x, tables);
    } else if (x.type == "stco" || x.type == "co64") {
      tables->push_back(x);
    }
  }
}

}  // namespace

std::vector<uint8_t> mp4_faststart(const std::vector<uint8_t>& in) {
  const std::vector<Box> top = boxes(in, 0, in.size());
  int moov = -1, first_mdat = -1;
  for (size_t i = 0; i < top.size(); ++i) {
    if (top[i].type == "moov" && moov < 0) moov = static_cast<int>(i);
    if (top[i].type == "mdat" && first_mdat < 0) first_mdat = static_cast<int>(i);
  }
  if (moov < 0) throw std::runtime_error("no moov box");
  if (first_mdat < 0 || moov < first_mdat) return in;
  // The new order: the boxes before the first mdat, moov, then the others in their order.
  std::vector<int> order;
  for (int i = 0; i < first_mdat; ++i) order.push_back(i);
  order.push_back(moov);
  for (int i = first_mdat; i < static_cast<int>(top.size()); ++i)
    if (i != moov) order.push_back(i);
  std::vector<uint64_t> new_start(top.size());
  uint64_t at = 0;
  for (int i : order) new_start[i] = at, at += top[i].size;
  std::vector<uint8_t> out;
  out.reserve(in.size());
  for (int i : order) out.insert(out.end(), in.begin() + top[i].start, in.begin() + top[i].start + top[i].size);
  // Shift each chunk offset with the top-level box it points into (moov's own bytes moved too).
  std::vector<Box> tables;
  chunk_tables(in, top[moov], &tables);
  const int64_t moov_shift = static_cast<int64_t>(new_start[moov]) - static_cast<int64_t>(top[moov].start);
  for (const Box& t : tables) {
    const int width = t.type == "co64" ? 8 : 4;
    const uint64_t body = t.start + t.header;
    if (t.size - t.header < 8) throw std::runtime_error("a chunk table without its count");
    const uint64_t count = be(in, body + 4, 4);
    if (count > (t.size - t.header - 8) / width) throw std::runtime_error("a chunk table past its box");
    for (uint64_t k = 0; k < count; ++k) {
      const uint64_t pos = body + 8 + k * width, off = be(in, pos, width);
      size_t owner = top.size();
      for (size_t i = 0; i < top.size(); ++i)
        if (off >= top[i].start && off < top[i].start + top[i].size) owner = i;
      if (owner == top.size()) throw std::runtime_error("a chunk offset outside the file");
      const uint64_t moved = off - top[owner].start + new_start[owner];
      if (width == 4 && moved > 0xffffffffULL) throw std::runtime_error("a 32-bit chunk offset would overflow");
      put_be(&out, pos + moov_shift, moved, width);
    }
  }
  return out;
}

bool mp4_faststart_file(const std::string& path, std::string* error) {
  try {
    std::ifstream f(path, std::ios::binary);
    if (!f) throw std::runtime_error("cannot read it");
    const std::vector<uint8_t> in((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
    const std::vector<uint8_t> out = mp4_faststart(in);
    if (out == in) return true;  // moov already first
    const std::string tmp = path + ".faststart";
    {
      std::ofstream o(tmp, std::ios::binary | std::ios::trunc);
      o.write(reinterpret_cast<const char*>(out.data()), static_cast<std::streamsize>(out.size()));
      if (!o) throw std::runtime_error("cannot write " + tmp);
    }
    std::filesystem::permissions(tmp, std::filesystem::status(path).permissions());
    std::filesystem::rename(tmp, path);
    return true;
  } catch (const std::exception& e) {
    if (error) *error = path + ": " + e.what();
    return false;
  }
}

}  // namespace lane
