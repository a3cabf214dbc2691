// LaNE's demonstration-guided reward (paper 4.3): epsilon (Eq. 11), the nearest demonstration
// state (Eq. 12) and the progress bonus alpha^(T_i* - t*) r_e (Eq. 13), on latent means.
// Distances are plain Euclidean ||mu1 - mu2|| (Eq. 10 with Q = I), never squared, everywhere.
// Pure functions; thread-safe.
#pragma once

#include <vector>

#include "core/nn/tensor.h"

namespace lane::embedder {

enum class BonusKind {
  kProgress,   // Eq. 13: alpha^(T_i* - t*) r_e
  kL2Inverse,  // ablation (paper 5.2): r_e * min(1, epsilon / d) at any distance (the paper's
              // "max" is read as min: the clip that keeps the Q bound)
  kNone,       // ablation: no exploration reward (SAC + PR + VC baseline)
};

struct BonusParams {
  BonusKind kind = BonusKind::kProgress;
  double alpha = 0.98;  // paper 7.9
  double r_e = 1.0;     // nominal exploration reward, |r_e| <= |r_live| (paper 4.4)
  // The bonus radius in units of epsilon (Eq. 13 gates at d <= epsilon: 1). Ours: with pixel
  // features the states of successful episodes sit a median ~3.5 epsilon from the nearest demo
  // state, so at 1 the bonus reaches only states near the demos' start (docs/EMBEDDER.md).
  double epsilon_scale = 1.0;
};

// The demonstration states o_t^i (Eq. 2) embedded: column j of z is demo demo[j] at step t[j].
struct DemoLatents {
  nn::Matf z;               // (latent_dim, N)
  std::vector<int> demo, t;  // per column
  std::vector<int> length;   // T_i per demo
  size_t size() const { return demo.size(); }
};

// d(o_t^i, o_{t+1}^i) for every demo i and step t < T_i (Eq. 10, Q = I).
std::vector<double> demo_step_distances(const DemoLatents& d);
// Eq. 11: the mean of demo_step_distances. 0 without any pair.
double compute_epsilon(const DemoLatents& d);

struct Nearest {
  int column = -1;  // column of DemoLatents::z
  int demo = -1, t = -1;
  float dist = 0;   // d(o', o_t*^i*)
};

// Eq. 12 for every column of queries (latent_dim, M): argmin over demo columns of the distance.
// Batched as ||q||^2 + ||d||^2 - 2 d^T q (one GEMM per block), then the winner's distance
// recomputed exactly. Ties go to the lowest column.
void nearest_demos(const DemoLatents& demos, const nn::Matf& queries, std::vector<Nearest>& out);

// Distance from a demo state within which Eq. 13 pays the bonus: epsilon_scale * epsilon.
inline double bonus_radius(double epsilon, const BonusParams& p) { return p.epsilon_scale * epsilon; }

// Eq. 13: the bonus r_e* of a reached observation o' (0 when d > epsilon_scale * epsilon, o' is a
// goal state, or there is no demo).
float bonus_of(const Nearest& n, const DemoLatents& demos, double epsilon, bool goal, const BonusParams& p);

}  // namespace lane::embedder
