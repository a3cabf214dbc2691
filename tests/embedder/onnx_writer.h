// Writes a tiny ONNX model by hand (core/protobuf_writer.h, no onnx package needed) for the onnx
// feature tests: y = Flatten(x) * W + b with x of shape (1, 3, S, S). Test helper only.
#pragma once

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "core/protobuf_writer.h"

namespace lane::embedder::testing {

// w: (3*S*S) x out row-major (Gemm B), b: out.
inline void write_linear_onnx(const std::string& path, int side, int out, const std::vector<float>& w,
                              const std::vector<float>& b) {
  namespace ox = lane::onnx;
  const int64_t in = int64_t(3) * side * side;
  ProtoWriter graph;
  graph.message(1, ox::node("Flatten", {"x"}, {"flat"}, "flatten", {ox::attr_int("axis", 1)}));
  // W stored (out, in), as PyTorch exports
  graph.message(1, ox::node("Gemm", {"flat", "W", "B"}, {"y"}, "gemm", {ox::attr_int("transB", 1)}));
  graph.bytes(2, "tiny");
  std::vector<float> wt(w.size());
  for (int64_t i = 0; i < in; ++i)
    for (int j = 0; j < out; ++j) wt[size_t(j) * size_t(in) + size_t(i)] = w[size_t(i) * out + j];
  graph.message(5, ox::float_tensor("W", {int64_t(out), in}, wt)).message(5, ox::float_tensor("B", {out}, b));
  graph.message(11, ox::value_info("x", {1, 3, side, side}));
  graph.message(12, ox::value_info("y", {1, out}));
  std::ofstream f(path, std::ios::binary);
  f << ox::model(graph, "lane-test", 13).str();
}

}  // namespace lane::embedder::testing
