// Kinematic and dynamic model of the arm, read from a URDF with urdfdom: link tree, joint limits,
// inertials and primitive shapes; forward kinematics, geometric Jacobians, joint-space mass
// matrix and gravity torques (Eigen, double). The physics engine builds its multibody from the
// same model. Immutable after load; const methods are thread-safe.
#pragma once

#include <Eigen/Dense>

#include <stdexcept>
#include <string>
#include <vector>

namespace lane {

struct RobotModelError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

constexpr int kArmDof = 7;
using Vec7 = Eigen::Matrix<double, kArmDof, 1>;
using Mat7 = Eigen::Matrix<double, kArmDof, kArmDof>;
using Jac6x7 = Eigen::Matrix<double, 6, kArmDof>;  // rows: linear (3), angular (3)

// A simple solid: box (size = full extents), cylinder along local z (size = radius, radius,
// length), or sphere (size = radius, radius, radius). `origin` is in the owning frame.
struct Primitive {
  enum Kind { kBox, kCylinder, kSphere };
  Kind kind = kBox;
  Eigen::Vector3d size = Eigen::Vector3d::Zero();
  Eigen::Isometry3d origin = Eigen::Isometry3d::Identity();
  Eigen::Vector4f rgba{0.8f, 0.8f, 0.8f, 1.f};
};

enum class JointType { kRoot, kFixed, kRevolute, kPrismatic };

struct RobotLink {
  std::string name;
  int parent = -1;  // index into links(); -1 for the root
  JointType joint = JointType::kRoot;
  std::string joint_name;
  Eigen::Isometry3d joint_origin = Eigen::Isometry3d::Identity();  // parent frame -> joint frame
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();                 // in the link frame
  double lower = 0, upper = 0, effort = 0, velocity = 0;
  int arm_index = -1;     // 0..6 for the arm's revolute joints
  int finger_index = -1;  // 0, 1 for the gripper's prismatic joints
  double mass = 0;
  Eigen::Vector3d com = Eigen::Vector3d::Zero();      // in the link frame (inertial axes = link axes)
  Eigen::Vector3d inertia = Eigen::Vector3d::Zero();  // principal moments about com
  std::vector<Primitive> collisions, visuals;
};

class RobotModel {
 public:
  // Throws RobotModelError with a one-line reason (file missing, parse error, not a 7-DoF arm
  // with two prismatic fingers, rotated inertial frames, missing tcp link).
  static RobotModel load_file(const std::string& path, const std::string& tcp_link = "panda_tcp");
  static RobotModel load_string(const std::string& xml, const std::string& tcp_link = "panda_tcp");

  const std::vector<RobotLink>& links() const { return links_; }
  int tcp_link() const { return tcp_; }
  const Vec7& lower() const { return lower_; }
  const Vec7& upper() const { return upper_; }
  const Vec7& effort() const { return effort_; }
  double finger_max() const { return finger_max_; }  // per finger, m (width = 2x)
  double finger_effort() const { return finger_effort_; }

  // World transform of every link frame (parents before children); fingers at `fingers` (m).
  void forward(const Vec7& q, const Eigen::Vector2d& fingers,
               std::vector<Eigen::Isometry3d>* frames) const;
  Eigen::Isometry3d tcp_pose(const Vec7& q, double finger = 0.0) const;
  // Geometric Jacobian of a point fixed to `link` (world coordinates) w.r.t. the arm joints.
  Jac6x7 jacobian(const std::vector<Eigen::Isometry3d>& frames, int link,
                  const Eigen::Vector3d& point_world) const;
  // M(q) and gravity torques g(q) (torque that holds the arm still; gravity along -z).
  Mat7 mass_matrix(const std::vector<Eigen::Isometry3d>& frames) const;
  Vec7 gravity(const std::vector<Eigen::Isometry3d>& frames, double g = 9.81) const;

 private:
  std::vector<RobotLink> links_;
  int tcp_ = -1;
  Vec7 lower_, upper_, effort_;
  double finger_max_ = 0.04, finger_effort_ = 70;
};

}  // namespace lane
