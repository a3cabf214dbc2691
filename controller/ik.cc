#include "controller/ik.h"

#include "controller/osc_controller.h"

namespace lane {

bool solve_ik(const RobotModel& model, const Eigen::Isometry3d& target, const Vec7& seed,
              Vec7* q, int iterations) {
  *q = seed;
  std::vector<Eigen::Isometry3d> frames;
  for (int it = 0; it < iterations; ++it) {
    model.forward(*q, Eigen::Vector2d::Zero(), &frames);
    const Eigen::Isometry3d& tcp = frames[model.tcp_link()];
    Eigen::Matrix<double, 6, 1> e;
    e.head<3>() = target.translation() - tcp.translation();
    e.tail<3>() = rotation_error(target.linear(), tcp.linear());
    if (e.head<3>().norm() < 1e-4 && e.tail<3>().norm() < 1e-3) return true;
    const Jac6x7 j = model.jacobian(frames, model.tcp_link(), tcp.translation());
    const Eigen::Matrix<double, 6, 6> jjt =
        j * j.transpose() + 1e-4 * Eigen::Matrix<double, 6, 6>::Identity();
    Vec7 dq = j.transpose() * jjt.ldlt().solve(e);
    // A little pull toward the seed in the nullspace keeps the posture natural.
    const Mat7 n = Mat7::Identity() - j.transpose() * jjt.ldlt().solve(j);
    dq += 0.1 * n * (seed - *q);
    *q = (*q + dq).cwiseMax(model.lower()).cwiseMin(model.upper());
  }
  return false;
}

}  // namespace lane
