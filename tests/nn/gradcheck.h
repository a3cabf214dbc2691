// Finite-difference gradient checks in double precision for layers, networks and losses.
#pragma once

#include <gtest/gtest.h>

#include <functional>

#include "core/nn/nn.h"

namespace lane::nn::testing {

// Tests run single-threaded: tiny GEMMs under OpenMP on a loaded 2-core machine are 50x slower.
// (Conv2d.ThreadCountDoesNotChangeResults covers the threaded path.)
inline const bool kSingleThreaded = (set_num_threads(1), true);

inline Matd random_mat(Eigen::Index r, Eigen::Index c, std::mt19937& rng, double scale = 1.0) {
  std::normal_distribution<double> n(0.0, scale);
  Matd m(r, c);
  for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = n(rng);
  return m;
}

// Max relative error |a - n| / max(1e-3, |a| + |n|) over entries; with central differences and
// h = 1e-6 a correct double gradient scores ~1e-8, a wrong one ~1e-1.
inline double rel_err(const Matd& analytic, const Matd& numeric) {
  double e = 0;
  for (Eigen::Index i = 0; i < analytic.size(); ++i) {
    const double a = analytic.data()[i], n = numeric.data()[i];
    e = std::max(e, std::abs(a - n) / std::max(1e-3, std::abs(a) + std::abs(n)));
  }
  return e;
}

// Numeric gradient of f() w.r.t. every entry of v (perturbed in place and restored).
inline Matd numeric_grad(Matd& v, const std::function<double()>& f, double h = 1e-6) {
  Matd g(v.rows(), v.cols());
  for (Eigen::Index i = 0; i < v.size(); ++i) {
    const double keep = v.data()[i];
    v.data()[i] = keep + h;
    const double fp = f();
    v.data()[i] = keep - h;
    const double fm = f();
    v.data()[i] = keep;
    g.data()[i] = (fp - fm) / (2 * h);
  }
  return g;
}

// Checks dL/dx and dL/dparams of a network for L = sum(R .* net(x)).
inline void check_network(Sequential<double>& net, Eigen::Index batch, std::mt19937& rng, double tol = 1e-6) {
  Matd x = random_mat(net.in_size(), batch, rng);
  const Matd r = random_mat(net.out_size(), batch, rng);
  Sequential<double>::Workspace ws;
  auto loss = [&] { return net.forward(x, ws).cwiseProduct(r).sum(); };
  net.zero_grad();
  loss();
  const Matd dx = *net.backward(r, ws, true);
  EXPECT_LT(rel_err(dx, numeric_grad(x, loss)), tol) << "dL/dx of " << net.describe();
  for (auto* p : net.params()) {
    const Matd analytic = p->grad;
    EXPECT_LT(rel_err(analytic, numeric_grad(p->value, loss)), tol) << "dL/d " << p->name;
  }
}

}  // namespace lane::nn::testing
