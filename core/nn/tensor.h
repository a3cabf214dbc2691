// Basic types of the neural-network core: batch-major matrices and named parameters.
// A batch is an Eigen column-major matrix of shape (features, batch): each sample's features are
// contiguous, so the buffer is batch-major. Param owns its value and gradient; not thread-safe.
#pragma once

#include <Eigen/Core>

#include <cstdint>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

namespace lane::nn {

template <class T>
using Mat = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;  // (features, batch)
template <class T>
using Vec = Eigen::Matrix<T, Eigen::Dynamic, 1>;
// Read-only view of a contiguous (features, batch) buffer, e.g. a replay batch.
template <class T>
using CMap = Eigen::Map<const Mat<T>>;
template <class T>
using MMap = Eigen::Map<Mat<T>>;

using Matf = Mat<float>;
using Matd = Mat<double>;

template <class T>
CMap<T> cmap(const Mat<T>& m) {
  return CMap<T>(m.data(), m.rows(), m.cols());
}

// Thrown on a shape mismatch between parameter sets, layers or a serialized blob.
struct ShapeError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

// A trainable tensor (stored as a matrix) and its accumulated gradient.
template <class T>
struct Param {
  Param() = default;
  Param(std::string n, Eigen::Index rows, Eigen::Index cols)
      : name(std::move(n)), value(Mat<T>::Zero(rows, cols)), grad(Mat<T>::Zero(rows, cols)) {}
  std::string name;
  Mat<T> value;
  Mat<T> grad;
};

// Parameter sets (for Adam, Polyak averaging, serialization) are lists of non-owning pointers.
template <class T>
using ParamList = std::vector<Param<T>*>;

template <class T>
ParamList<T> join(ParamList<T> a, const ParamList<T>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// Sets every gradient in the list to zero.
template <class T>
void zero_grad(const ParamList<T>& ps) {
  for (auto* p : ps) p->grad.setZero();
}

// Total number of scalars in a parameter set.
template <class T>
int64_t count_scalars(const ParamList<T>& ps) {
  int64_t n = 0;
  for (auto* p : ps) n += p->value.size();
  return n;
}

// out = [a; b] stacked along features (the "concat of inputs" used by Q(h, a)).
template <class T>
void concat_features(const Eigen::Ref<const Mat<T>>& a, const Eigen::Ref<const Mat<T>>& b, Mat<T>& out) {
  if (a.cols() != b.cols()) throw ShapeError("concat_features: batch sizes differ");
  out.resize(a.rows() + b.rows(), a.cols());
  out.topRows(a.rows()) = a;
  out.bottomRows(b.rows()) = b;
}

}  // namespace lane::nn
