#include "controller/robot_model.h"

#include <console_bridge/console.h>
#include <urdf_parser/urdf_parser.h>

#include <fstream>
#include <functional>
#include <sstream>

namespace lane {
namespace {

Eigen::Isometry3d to_iso(const urdf::Pose& p) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.translation() = Eigen::Vector3d(p.position.x, p.position.y, p.position.z);
  t.linear() = Eigen::Quaterniond(p.rotation.w, p.rotation.x, p.rotation.y, p.rotation.z)
                   .normalized()
                   .toRotationMatrix();
  return t;
}

bool to_primitive(const urdf::GeometrySharedPtr& g, const urdf::Pose& origin, Primitive* out) {
  if (!g) return false;
  out->origin = to_iso(origin);
  switch (g->type) {
    case urdf::Geometry::BOX: {
      auto b = std::static_pointer_cast<urdf::Box>(g);
      out->kind = Primitive::kBox;
      out->size = Eigen::Vector3d(b->dim.x, b->dim.y, b->dim.z);
      return true;
    }
    case urdf::Geometry::CYLINDER: {
      auto c = std::static_pointer_cast<urdf::Cylinder>(g);
      out->kind = Primitive::kCylinder;
      out->size = Eigen::Vector3d(c->radius, c->radius, c->length);
      return true;
    }
    case urdf::Geometry::SPHERE: {
      auto s = std::static_pointer_cast<urdf::Sphere>(g);
      out->kind = Primitive::kSphere;
      out->size = Eigen::Vector3d::Constant(s->radius);
      return true;
    }
    default:
      return false;  // meshes are not supported: primitives only
  }
}

}  // namespace

RobotModel RobotModel::load_file(const std::string& path, const std::string& tcp_link) {
  std::ifstream in(path);
  if (!in) throw RobotModelError("robot URDF: cannot open '" + path + "'");
  std::stringstream ss;
  ss << in.rdbuf();
  try {
    return load_string(ss.str(), tcp_link);
  } catch (const RobotModelError& e) {
    throw RobotModelError(std::string(e.what()) + " (" + path + ")");
  }
}

RobotModel RobotModel::load_string(const std::string& xml, const std::string& tcp_link) {
  urdf::ModelInterfaceSharedPtr m;
  // urdfdom reports parse details through console_bridge on stderr; our error is one line.
  console_bridge::setLogLevel(console_bridge::CONSOLE_BRIDGE_LOG_NONE);
  try {
    m = urdf::parseURDF(xml);
  } catch (const std::exception& e) {
    throw RobotModelError(std::string("robot URDF does not parse: ") + e.what());
  }
  if (!m || !m->getRoot()) throw RobotModelError("robot URDF does not parse");

  RobotModel r;
  // Depth-first, parents before children; children in name order for a stable layout.
  std::function<void(const urdf::LinkConstSharedPtr&, int)> visit =
      [&](const urdf::LinkConstSharedPtr& l, int parent) {
        RobotLink link;
        link.name = l->name;
        link.parent = parent;
        if (auto j = l->parent_joint) {
          link.joint_name = j->name;
          link.joint_origin = to_iso(j->parent_to_joint_origin_transform);
          link.axis = Eigen::Vector3d(j->axis.x, j->axis.y, j->axis.z);
          if (link.axis.norm() > 0) link.axis.normalize();
          switch (j->type) {
            case urdf::Joint::FIXED: link.joint = JointType::kFixed; break;
            case urdf::Joint::REVOLUTE: link.joint = JointType::kRevolute; break;
            case urdf::Joint::PRISMATIC: link.joint = JointType::kPrismatic; break;
            default:
              throw RobotModelError("robot URDF: joint '" + j->name +
                                    "' has an unsupported type (fixed, revolute, prismatic only)");
          }
          if (link.joint != JointType::kFixed) {
            if (!j->limits)
              throw RobotModelError("robot URDF: joint '" + j->name + "' has no <limit>");
            link.lower = j->limits->lower;
            link.upper = j->limits->upper;
            link.effort = j->limits->effort;
            link.velocity = j->limits->velocity;
            if (!(link.lower < link.upper))
              throw RobotModelError("robot URDF: joint '" + j->name + "' has lower >= upper");
          }
        }
        if (l->inertial) {
          const auto& in = *l->inertial;
          if (std::abs(in.origin.rotation.x) + std::abs(in.origin.rotation.y) +
                  std::abs(in.origin.rotation.z) > 1e-9)
            throw RobotModelError("robot URDF: link '" + l->name +
                                  "' has a rotated inertial frame (rpy must be 0)");
          link.mass = in.mass;
          link.com = Eigen::Vector3d(in.origin.position.x, in.origin.position.y,
                                     in.origin.position.z);
          link.inertia = Eigen::Vector3d(in.ixx, in.iyy, in.izz);
        }
        for (const auto& c : l->collision_array) {
          Primitive p;
          if (!to_primitive(c->geometry, c->origin, &p))
            throw RobotModelError("robot URDF: link '" + l->name +
                                  "' has a non-primitive collision geometry");
          link.collisions.push_back(p);
        }
        for (const auto& v : l->visual_array) {
          Primitive p;
          if (!to_primitive(v->geometry, v->origin, &p)) continue;
          if (v->material)
            p.rgba = Eigen::Vector4f(v->material->color.r, v->material->color.g,
                                     v->material->color.b, v->material->color.a);
          link.visuals.push_back(p);
        }
        const int self = static_cast<int>(r.links_.size());
        r.links_.push_back(link);
        auto children = l->child_links;
        std::sort(children.begin(), children.end(),
                  [](const urdf::LinkSharedPtr& a, const urdf::LinkSharedPtr& b) {
                    return a->name < b->name;
                  });
        for (const auto& c : children) visit(c, self);
      };
  visit(m->getRoot(), -1);

  for (size_t i = 0; i < r.links_.size(); ++i)
    if (r.links_[i].name == tcp_link) r.tcp_ = static_cast<int>(i);
  if (r.tcp_ < 0) throw RobotModelError("robot URDF: no tool link '" + tcp_link + "'");
  // The arm joints are the revolute joints on the path root -> tcp, numbered from the root.
  std::vector<int> path;
  for (int i = r.tcp_; i >= 0; i = r.links_[i].parent) path.push_back(i);
  std::reverse(path.begin(), path.end());
  int n = 0;
  for (int i : path) {
    auto& l = r.links_[i];
    if (l.joint == JointType::kPrismatic)
      throw RobotModelError("robot URDF: prismatic joint on the arm chain");
    if (l.joint != JointType::kRevolute) continue;
    if (n >= kArmDof) throw RobotModelError("robot URDF: more than 7 arm joints");
    l.arm_index = n;
    r.lower_[n] = l.lower;
    r.upper_[n] = l.upper;
    r.effort_[n] = l.effort;
    ++n;
  }
  if (n != kArmDof) throw RobotModelError("robot URDF: the arm needs exactly 7 revolute joints");
  int f = 0;
  for (auto& l : r.links_) {
    if (l.joint == JointType::kRevolute && l.arm_index < 0)
      throw RobotModelError("robot URDF: revolute joint '" + l.joint_name + "' off the arm chain");
    if (l.joint != JointType::kPrismatic) continue;
    if (f >= 2) throw RobotModelError("robot URDF: more than two finger joints");
    l.finger_index = f++;
    r.finger_max_ = l.upper;
    r.finger_effort_ = l.effort;
  }
  if (f != 2) throw RobotModelError("robot URDF: the gripper needs exactly two prismatic fingers");
  return r;
}

void RobotModel::forward(const Vec7& q, const Eigen::Vector2d& fingers,
                         std::vector<Eigen::Isometry3d>* frames) const {
  frames->resize(links_.size());
  for (size_t i = 0; i < links_.size(); ++i) {
    const auto& l = links_[i];
    Eigen::Isometry3d t = l.parent < 0 ? Eigen::Isometry3d::Identity()
                                       : (*frames)[l.parent] * l.joint_origin;
    if (l.joint == JointType::kRevolute)
      t.rotate(Eigen::AngleAxisd(q[l.arm_index], l.axis));
    else if (l.joint == JointType::kPrismatic)
      t.translate(l.axis * fingers[l.finger_index]);
    (*frames)[i] = t;
  }
}

Eigen::Isometry3d RobotModel::tcp_pose(const Vec7& q, double finger) const {
  std::vector<Eigen::Isometry3d> frames;
  forward(q, Eigen::Vector2d(finger, finger), &frames);
  return frames[tcp_];
}

Jac6x7 RobotModel::jacobian(const std::vector<Eigen::Isometry3d>& frames, int link,
                            const Eigen::Vector3d& p) const {
  Jac6x7 j = Jac6x7::Zero();
  for (int i = link; i >= 0; i = links_[i].parent) {
    const auto& l = links_[i];
    if (l.arm_index < 0) continue;
    const Eigen::Vector3d z = frames[i].linear() * l.axis;
    const Eigen::Vector3d o = frames[i].translation();
    j.block<3, 1>(0, l.arm_index) = z.cross(p - o);
    j.block<3, 1>(3, l.arm_index) = z;
  }
  return j;
}

Mat7 RobotModel::mass_matrix(const std::vector<Eigen::Isometry3d>& frames) const {
  Mat7 m = Mat7::Zero();
  for (size_t i = 0; i < links_.size(); ++i) {
    const auto& l = links_[i];
    if (l.mass <= 0) continue;
    const Eigen::Vector3d c = frames[i] * l.com;
    const Jac6x7 j = jacobian(frames, static_cast<int>(i), c);
    const Eigen::Matrix3d r = frames[i].linear();
    const Eigen::Matrix3d inertia = r * l.inertia.asDiagonal() * r.transpose();
    m += l.mass * j.topRows<3>().transpose() * j.topRows<3>() +
         j.bottomRows<3>().transpose() * inertia * j.bottomRows<3>();
  }
  return m;
}

Vec7 RobotModel::gravity(const std::vector<Eigen::Isometry3d>& frames, double g) const {
  Vec7 tau = Vec7::Zero();
  for (size_t i = 0; i < links_.size(); ++i) {
    const auto& l = links_[i];
    if (l.mass <= 0) continue;
    const Jac6x7 j = jacobian(frames, static_cast<int>(i), frames[i] * l.com);
    tau += j.topRows<3>().transpose() * Eigen::Vector3d(0, 0, l.mass * g);
  }
  return tau;
}

}  // namespace lane
