#include "core/nn/serialize.h"

#include <cstring>
#include <fstream>
#include <iterator>
#include <type_traits>

namespace lane::nn {

namespace {

const char kMagic[4] = {'L', 'N', 'N', 'W'};

template <class U>
uint8_t* put(uint8_t* o, U v) {
  for (size_t i = 0; i < sizeof(U); ++i) o[i] = uint8_t((uint64_t(v) >> (8 * i)) & 0xff);
  return o + sizeof(U);
}

constexpr bool kLittleEndian = __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__;

// n float32 values to little-endian bytes (bulk copy on little-endian hosts).
template <class T>
void put_floats(uint8_t* o, const T* v, Eigen::Index n) {
  if (kLittleEndian && std::is_same<T, float>::value) {
    std::memcpy(o, v, size_t(n) * 4);
    return;
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    const float f = float(v[i]);
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    o = put<uint32_t>(o, bits);
  }
}

template <class T>
void get_floats(const uint8_t* src, T* v, Eigen::Index n) {
  if (kLittleEndian && std::is_same<T, float>::value) {
    std::memcpy(v, src, size_t(n) * 4);
    return;
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    const uint32_t bits = uint32_t(src[4 * i]) | uint32_t(src[4 * i + 1]) << 8 | uint32_t(src[4 * i + 2]) << 16 |
                          uint32_t(src[4 * i + 3]) << 24;
    float f;
    std::memcpy(&f, &bits, 4);
    v[i] = T(f);
  }
}

struct Reader {
  const uint8_t* p;
  size_t n, off = 0;
  void need(size_t k, const char* what) {
    if (n - off < k) throw FormatError(std::string("weights: truncated at byte ") + std::to_string(off) + " (" + what + ")");
  }
  template <class U>
  U get(const char* what) {
    need(sizeof(U), what);
    uint64_t v = 0;
    for (size_t i = 0; i < sizeof(U); ++i) v |= uint64_t(p[off + i]) << (8 * i);
    off += sizeof(U);
    return U(v);
  }
};

static_assert(sizeof(float) == 4, "float32 expected");

}  // namespace

template <class T>
std::vector<uint8_t> serialize_params(const ParamList<T>& ps) {
  size_t total = 12;
  for (auto* p : ps) total += 2 + p->name.size() + 8 + 4 * size_t(p->value.size());
  std::vector<uint8_t> out(total);
  uint8_t* o = out.data();
  std::memcpy(o, kMagic, 4);
  o = put<uint32_t>(o + 4, kParamFormatVersion);
  o = put<uint32_t>(o, uint32_t(ps.size()));
  for (auto* p : ps) {
    if (p->name.size() > 65535) throw FormatError("weights: tensor name too long");
    o = put<uint16_t>(o, uint16_t(p->name.size()));
    std::memcpy(o, p->name.data(), p->name.size());
    o += p->name.size();
    o = put<uint32_t>(o, uint32_t(p->value.rows()));
    o = put<uint32_t>(o, uint32_t(p->value.cols()));
    put_floats(o, p->value.data(), p->value.size());
    o += 4 * size_t(p->value.size());
  }
  return out;
}

template <class T>
void deserialize_params(const uint8_t* data, size_t size, const ParamList<T>& ps) {
  Reader r{data, size};
  r.need(4, "magic");
  if (std::memcmp(data, kMagic, 4) != 0) throw FormatError("weights: bad magic (not a LaNE parameter blob)");
  r.off = 4;
  const uint32_t version = r.get<uint32_t>("version");
  if (version != kParamFormatVersion)
    throw FormatError("weights: format version " + std::to_string(version) + ", this build reads " +
                      std::to_string(kParamFormatVersion));
  const uint32_t count = r.get<uint32_t>("count");
  if (count != ps.size())
    throw FormatError("weights: " + std::to_string(count) + " tensors in data, " + std::to_string(ps.size()) +
                      " expected");
  // Pass 1: validate everything, remember where each tensor's data starts.
  std::vector<size_t> starts(count);
  for (uint32_t k = 0; k < count; ++k) {
    const uint16_t len = r.get<uint16_t>("name length");
    r.need(len, "name");
    const std::string name(reinterpret_cast<const char*>(data + r.off), len);
    r.off += len;
    const uint32_t rows = r.get<uint32_t>("rows"), cols = r.get<uint32_t>("cols");
    const Param<T>& p = *ps[k];
    if (name != p.name)
      throw FormatError("weights: tensor " + std::to_string(k) + " is '" + name + "' in data, '" + p.name +
                        "' expected");
    if (rows != p.value.rows() || cols != p.value.cols())
      throw FormatError("weights: tensor '" + name + "' has shape " + std::to_string(rows) + "x" +
                        std::to_string(cols) + " in data, " + std::to_string(p.value.rows()) + "x" +
                        std::to_string(p.value.cols()) + " expected");
    const size_t bytes = size_t(rows) * cols * 4;
    r.need(bytes, "tensor data");
    starts[k] = r.off;
    r.off += bytes;
  }
  if (r.off != size)
    throw FormatError("weights: " + std::to_string(size - r.off) + " trailing bytes after the last tensor");
  // Pass 2: copy.
  for (uint32_t k = 0; k < count; ++k) {
    Param<T>& p = *ps[k];
    get_floats(data + starts[k], p.value.data(), p.value.size());
  }
}

template <class T>
void save_params(const std::string& path, const ParamList<T>& ps) {
  const auto bytes = serialize_params(ps);
  const std::string tmp = path + ".tmp";
  {
    std::ofstream f(tmp, std::ios::binary | std::ios::trunc);
    if (!f) throw std::runtime_error("save_params: cannot open " + tmp);
    f.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
    if (!f) throw std::runtime_error("save_params: write failed: " + tmp);
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw std::runtime_error("save_params: rename to " + path + " failed");
}

template <class T>
void load_params(const std::string& path, const ParamList<T>& ps) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error("load_params: cannot open " + path);
  std::vector<uint8_t> bytes((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
  deserialize_params(bytes.data(), bytes.size(), ps);
}

template std::vector<uint8_t> serialize_params<float>(const ParamList<float>&);
template std::vector<uint8_t> serialize_params<double>(const ParamList<double>&);
template void deserialize_params<float>(const uint8_t*, size_t, const ParamList<float>&);
template void deserialize_params<double>(const uint8_t*, size_t, const ParamList<double>&);
template void save_params<float>(const std::string&, const ParamList<float>&);
template void save_params<double>(const std::string&, const ParamList<double>&);
template void load_params<float>(const std::string&, const ParamList<float>&);
template void load_params<double>(const std::string&, const ParamList<double>&);

}  // namespace lane::nn
