// Writes a tiny ONNX model by hand (protobuf wire format, no onnx package needed) for the onnx
// feature tests: y = Flatten(x) * W + b with x of shape (1, 3, S, S). Test helper only.
#pragma once

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

namespace lane::embedder::testing {

class Pb {
 public:
  std::string s;
  void varint(uint64_t v) {
    while (v >= 0x80) {
      s.push_back(char((v & 0x7f) | 0x80));
      v >>= 7;
    }
    s.push_back(char(v));
  }
  void key(int field, int wire) { varint(uint64_t(field) << 3 | uint64_t(wire)); }
  Pb& i(int field, uint64_t v) {
    key(field, 0);
    varint(v);
    return *this;
  }
  Pb& str(int field, const std::string& v) {
    key(field, 2);
    varint(v.size());
    s += v;
    return *this;
  }
  Pb& msg(int field, const Pb& m) { return str(field, m.s); }
};

inline Pb tensor_value_info(const std::string& name, const std::vector<int64_t>& dims) {
  Pb shape;
  for (auto d : dims) shape.msg(1, Pb().i(1, uint64_t(d)));  // Dimension.dim_value
  Pb tensor;
  tensor.i(1, 1).msg(2, shape);  // elem_type FLOAT, shape
  Pb type;
  type.msg(1, tensor);  // TypeProto.tensor_type
  Pb vi;
  vi.str(1, name).msg(2, type);
  return vi;
}

inline Pb float_tensor(const std::string& name, const std::vector<int64_t>& dims, const std::vector<float>& v) {
  Pb t;
  for (auto d : dims) t.i(1, uint64_t(d));
  t.i(2, 1);  // FLOAT
  t.str(8, name);
  t.str(9, std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(float)));  // raw_data (LE)
  return t;
}

// w: (3*S*S) x out row-major (Gemm B), b: out.
inline void write_linear_onnx(const std::string& path, int side, int out, const std::vector<float>& w,
                              const std::vector<float>& b) {
  const int64_t in = int64_t(3) * side * side;
  Pb flatten;
  flatten.str(1, "x").str(2, "flat").str(3, "flatten").str(4, "Flatten");
  flatten.msg(5, Pb().str(1, "axis").i(3, 1).i(20, 2));  // AttributeProto INT
  Pb gemm;
  gemm.str(1, "flat").str(1, "W").str(1, "B").str(2, "y").str(3, "gemm").str(4, "Gemm");
  gemm.msg(5, Pb().str(1, "transB").i(3, 1).i(20, 2));  // W stored (out, in), as PyTorch exports
  Pb graph;
  graph.msg(1, flatten).msg(1, gemm).str(2, "tiny");
  std::vector<float> wt(w.size());
  for (int64_t i = 0; i < in; ++i)
    for (int j = 0; j < out; ++j) wt[size_t(j) * size_t(in) + size_t(i)] = w[size_t(i) * out + j];
  graph.msg(5, float_tensor("W", {int64_t(out), in}, wt)).msg(5, float_tensor("B", {out}, b));
  graph.msg(11, tensor_value_info("x", {1, 3, side, side}));
  graph.msg(12, tensor_value_info("y", {1, out}));
  Pb model;
  model.i(1, 7).str(2, "lane-test").msg(7, graph).msg(8, Pb().str(1, "").i(2, 13));
  std::ofstream f(path, std::ios::binary);
  f << model.s;
}

}  // namespace lane::embedder::testing
