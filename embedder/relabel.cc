#include "embedder/relabel.h"

#include <algorithm>
#include <cmath>

namespace lane::embedder {

std::vector<double> demo_step_distances(const DemoLatents& d) {
  std::vector<double> out;
  for (size_t j = 0; j + 1 < d.size(); ++j)
    if (d.demo[j] == d.demo[j + 1] && d.t[j + 1] == d.t[j] + 1)
      out.push_back(double((d.z.col(Eigen::Index(j)) - d.z.col(Eigen::Index(j + 1))).norm()));
  return out;
}

double compute_epsilon(const DemoLatents& d) {
  const std::vector<double> steps = demo_step_distances(d);
  double sum = 0;
  for (double s : steps) sum += s;
  return steps.empty() ? 0.0 : sum / double(steps.size());
}

void nearest_demos(const DemoLatents& demos, const nn::Matf& q, std::vector<Nearest>& out) {
  const Eigen::Index m = q.cols(), nd = demos.z.cols();
  out.assign(size_t(m), Nearest{});
  if (nd == 0 || m == 0) return;
  if (q.rows() != demos.z.rows()) throw nn::ShapeError("nearest_demos: latent sizes differ");
  const Eigen::RowVectorXf dn = demos.z.colwise().squaredNorm();
  constexpr Eigen::Index kBlock = 4096;
  nn::Matf g;
  for (Eigen::Index b0 = 0; b0 < m; b0 += kBlock) {
    const Eigen::Index nb = std::min(kBlock, m - b0);
    // d^2(j, i) - ||q_i||^2 = ||d_j||^2 - 2 d_j . q_i (the query norm does not change the argmin).
    g.noalias() = demos.z.transpose() * q.middleCols(b0, nb);
    for (Eigen::Index i = 0; i < nb; ++i) {
      Eigen::Index best = 0;
      float bv = dn[0] - 2 * g(0, i);
      for (Eigen::Index j = 1; j < nd; ++j) {
        const float v = dn[j] - 2 * g(j, i);
        if (v < bv) {
          bv = v;
          best = j;
        }
      }
      Nearest& r = out[size_t(b0 + i)];
      r.column = int(best);
      r.demo = demos.demo[size_t(best)];
      r.t = demos.t[size_t(best)];
      r.dist = (q.col(b0 + i) - demos.z.col(best)).norm();
    }
  }
}

float bonus_of(const Nearest& n, const DemoLatents& demos, double epsilon, bool goal, const BonusParams& p) {
  if (n.column < 0 || goal || p.kind == BonusKind::kNone) return 0.0f;
  const double radius = bonus_radius(epsilon, p);
  if (p.kind == BonusKind::kL2Inverse) {  // no gate: min(1, radius/d) is 1 inside the radius
    const double d = double(n.dist);
    return float(p.r_e * (d <= 0 ? 1.0 : std::min(1.0, radius / d)));
  }
  if (double(n.dist) > radius) return 0.0f;  // Eq. 13, case 2
  const int steps_to_go = demos.length[size_t(n.demo)] - n.t;  // T_i* - t*
  return float(std::pow(p.alpha, double(steps_to_go)) * p.r_e);  // Eq. 13, case 1
}

}  // namespace lane::embedder
