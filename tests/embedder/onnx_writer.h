// Writes small ONNX models by hand (core/interop/protobuf_writer.h, no onnx package needed) for the onnx
// feature tests and benchmark: y = Flatten(x) * W + b, and a conv stack (Conv + Relu per layer,
// GlobalAveragePool, Flatten), x of shape (1, 3, S, S). Test helper only.
#pragma once

#include <cstdint>
#include <fstream>
#include <string>
#include <vector>

#include "core/interop/protobuf_writer.h"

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

// One Conv + Relu layer: `out` filters of k x k, stride, no padding; w (out, in, k, k) row-major.
struct ConvLayer {
  int out = 0, k = 3, stride = 1;
  std::vector<float> w, b;
};

// x (1, 3, S, S) -> layers -> GlobalAveragePool -> Flatten: y (1, last out).
inline void write_conv_onnx(const std::string& path, int side, const std::vector<ConvLayer>& layers) {
  namespace ox = lane::onnx;
  ProtoWriter graph;
  std::string x = "x";
  int in = 3;
  for (size_t i = 0; i < layers.size(); ++i) {
    const ConvLayer& l = layers[i];
    const std::string n = std::to_string(i), conv = "conv" + n, relu = "relu" + n;
    graph.message(1, ox::node("Conv", {x, "W" + n, "B" + n}, {conv}, conv,
                              {ox::attr_ints("kernel_shape", {l.k, l.k}), ox::attr_ints("strides", {l.stride, l.stride}),
                               ox::attr_ints("pads", {0, 0, 0, 0})}));
    graph.message(1, ox::node("Relu", {conv}, {relu}, relu));
    graph.message(5, ox::float_tensor("W" + n, {l.out, in, l.k, l.k}, l.w)).message(5, ox::float_tensor("B" + n, {l.out}, l.b));
    x = relu;
    in = l.out;
  }
  graph.message(1, ox::node("GlobalAveragePool", {x}, {"gap"}, "gap"));
  graph.message(1, ox::node("Flatten", {"gap"}, {"y"}, "flatten", {ox::attr_int("axis", 1)}));
  graph.bytes(2, "conv");
  graph.message(11, ox::value_info("x", {1, 3, side, side}));
  graph.message(12, ox::value_info("y", {1, in}));
  std::ofstream f(path, std::ios::binary);
  f << ox::model(graph, "lane-test", 13).str();
}

}  // namespace lane::embedder::testing
