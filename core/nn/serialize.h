// Versioned binary format of a parameter set: the bytes saved to disk and sent over LCM as policy
// weights. Loading checks every tensor's name and shape against the receiving set first and
// changes nothing unless all match (an actor keeps its last good weights). Stateless functions.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/nn/tensor.h"

namespace lane::nn {

// Layout (little-endian): "LNNW" | u32 version (=1) | u32 tensor count | per tensor:
// u16 name length, name bytes, u32 rows, u32 cols, rows*cols float32 in column-major order.
constexpr uint32_t kParamFormatVersion = 1;

struct FormatError : ShapeError {
  using ShapeError::ShapeError;
};

template <class T>
std::vector<uint8_t> serialize_params(const ParamList<T>& ps);
// Throws FormatError (naming the tensor, file shape and expected shape) on any mismatch.
template <class T>
void deserialize_params(const uint8_t* data, size_t size, const ParamList<T>& ps);
template <class T>
void deserialize_params(const std::vector<uint8_t>& bytes, const ParamList<T>& ps) {
  deserialize_params(bytes.data(), bytes.size(), ps);
}

template <class T>
void save_params(const std::string& path, const ParamList<T>& ps);
template <class T>
void load_params(const std::string& path, const ParamList<T>& ps);

}  // namespace lane::nn
