// Robot chain from a URDF (urdfdom) and its real-time kinematics. Conventions: robot.hpp, docs/conventions.md.
#include "liesvf/control/robot.hpp"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>
#include <urdf_model/model.h>

#include "../io/urdf_parse.hpp"
#include "liesvf/errors.hpp"

namespace liesvf {
namespace detail {

// One movable joint: the fixed transform from the previous joint's moved frame (or the base) to this joint's
// frame, then the motion about / along `axis` (unit, joint frame). Fixed joints are folded into `R`, `p`.
struct Step {
  Eigen::Matrix3d R;
  Eigen::Vector3d p;
  Eigen::Vector3d axis;
  bool prismatic;
};

struct RobotModel {
  std::string base, tip;
  std::vector<std::string> joint_names;
  JointLimits limits;
  KDL::Chain chain;
  std::vector<Step> steps;
  Eigen::Matrix3d tip_R = Eigen::Matrix3d::Identity();  // last joint's moved frame -> tip link frame
  Eigen::Vector3d tip_p = Eigen::Vector3d::Zero();
};

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// Rodrigues' formula for a unit axis: c I + s [a]x + (1 - c) a a^T.
inline Eigen::Matrix3d axis_rotation(const Eigen::Vector3d& a, double angle) {
  const double sn = std::sin(angle), cs = std::cos(angle), t = 1.0 - cs;
  Eigen::Matrix3d Q;
  Q << cs + t * a.x() * a.x(), t * a.x() * a.y() - sn * a.z(), t * a.x() * a.z() + sn * a.y(),
      t * a.x() * a.y() + sn * a.z(), cs + t * a.y() * a.y(), t * a.y() * a.z() - sn * a.x(),
      t * a.x() * a.z() - sn * a.y(), t * a.y() * a.z() + sn * a.x(), cs + t * a.z() * a.z();
  return Q;
}

// The whole recursion, shared by Kinematics (no allocation: the Jacobian's own columns hold the joint origins
// until the tip position is known) and the convenience calls. jac may be null (pose only).
template <typename JacRef>
void forward(const RobotModel& m, const Eigen::Ref<const Eigen::VectorXd>& q, Eigen::Matrix4d& pose, JacRef* jac) {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
  const int n = static_cast<int>(m.steps.size());
  for (int i = 0; i < n; ++i) {
    const Step& s = m.steps[static_cast<size_t>(i)];
    p += R * s.p;
    R = R * s.R;
    const Eigen::Vector3d z = R * s.axis;  // unchanged by the joint's own rotation
    if (jac) {
      jac->col(i).template head<3>() = p;  // joint origin, replaced below by the linear part
      jac->col(i).template tail<3>() = z;
    }
    if (s.prismatic) {
      p += z * q[i];
    } else {
      R = R * axis_rotation(s.axis, q[i]);
    }
  }
  p += R * m.tip_p;
  R = R * m.tip_R;
  if (jac) {
    for (int i = 0; i < n; ++i) {
      const Eigen::Vector3d z = jac->col(i).template tail<3>();
      if (m.steps[static_cast<size_t>(i)].prismatic) {
        jac->col(i).template head<3>() = z;
        jac->col(i).template tail<3>().setZero();
      } else {
        const Eigen::Vector3d o = jac->col(i).template head<3>();
        jac->col(i).template head<3>() = z.cross(p - o);
      }
    }
  }
  pose.setIdentity();
  pose.topLeftCorner<3, 3>() = R;
  pose.topRightCorner<3, 1>() = p;
}

bool finite3(double x, double y, double z) { return std::isfinite(x) && std::isfinite(y) && std::isfinite(z); }

std::shared_ptr<const RobotModel> build(const std::string& xml, const std::string& base, const std::string& tip,
                                        const std::string& source) {
  const std::string where = "URDF " + source + ": ";
  const urdf::ModelInterfaceSharedPtr urdf_model = parse_urdf_checked(xml, where);
  const CutLinkGraph cut_on_exit{urdf_model};

  if (!urdf_model->getLink(base)) throw ModelError(where + "no link named '" + base + "' (base)");
  urdf::LinkConstSharedPtr link = urdf_model->getLink(tip);
  if (!link) throw ModelError(where + "no link named '" + tip + "' (tip)");
  if (base == tip) throw ModelError(where + "base and tip are the same link '" + base + "'");

  // Walk tip -> base through parent joints.
  std::vector<urdf::JointConstSharedPtr> path;
  // urdfdom accepts some cycles (a link with two parents, a joint that is its own parent); a walk longer than
  // the number of joints has gone round one.
  const std::size_t max_depth = urdf_model->joints_.size();
  while (link->name != base) {
    if (path.size() > max_depth) throw ModelError(where + "the kinematic graph has a cycle above '" + tip + "'");
    if (!link->parent_joint) {
      throw ModelError(where + "base '" + base + "' is not an ancestor of tip '" + tip +
                       "' (they are not on one branch from base to tip)");
    }
    path.push_back(link->parent_joint);
    link = urdf_model->getLink(link->parent_joint->parent_link_name);
    if (!link) throw ModelError(where + "joint '" + path.back()->name + "' has an unknown parent link");
  }

  auto m = std::make_shared<RobotModel>();
  m->base = base;
  m->tip = tip;
  m->chain = KDL::Chain();
  std::vector<double> lower, upper, velocity;
  // Accumulated fixed transform since the last movable joint's moved frame.
  Eigen::Matrix3d acc_R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d acc_p = Eigen::Vector3d::Zero();

  for (auto it = path.rbegin(); it != path.rend(); ++it) {
    const urdf::Joint& j = **it;
    const std::string jw = where + "joint '" + j.name + "': ";
    const urdf::Pose& o = j.parent_to_joint_origin_transform;
    if (!finite3(o.position.x, o.position.y, o.position.z) ||
        !finite3(o.rotation.x, o.rotation.y, o.rotation.z) || !std::isfinite(o.rotation.w)) {
      throw ModelError(jw + "non-finite origin");
    }
    // urdfdom stores rpy as the quaternion of Rz(yaw) Ry(pitch) Rx(roll).
    const Eigen::Quaterniond quat(o.rotation.w, o.rotation.x, o.rotation.y, o.rotation.z);
    if (quat.norm() < 0.5) throw ModelError(jw + "degenerate origin rotation");
    const Eigen::Matrix3d Ro = quat.normalized().toRotationMatrix();
    const Eigen::Vector3d po(o.position.x, o.position.y, o.position.z);
    const KDL::Frame f_origin(KDL::Rotation(Ro(0, 0), Ro(0, 1), Ro(0, 2), Ro(1, 0), Ro(1, 1), Ro(1, 2), Ro(2, 0),
                                            Ro(2, 1), Ro(2, 2)),
                              KDL::Vector(po.x(), po.y(), po.z()));

    // Compose the fixed part into the pending transform.
    acc_p += acc_R * po;
    acc_R = acc_R * Ro;

    switch (j.type) {
      case urdf::Joint::FIXED:
        m->chain.addSegment(KDL::Segment(j.child_link_name, KDL::Joint(j.name, KDL::Joint::Fixed), f_origin));
        continue;
      case urdf::Joint::REVOLUTE:
      case urdf::Joint::CONTINUOUS:
      case urdf::Joint::PRISMATIC:
        break;
      case urdf::Joint::FLOATING:
        throw ModelError(jw + "floating joints are not supported on a chain");
      case urdf::Joint::PLANAR:
        throw ModelError(jw + "planar joints are not supported on a chain");
      default:
        throw ModelError(jw + "unknown joint type");
    }
    if (j.mimic) throw ModelError(jw + "mimic joints are not supported (the chain would not be independent)");

    Eigen::Vector3d axis(j.axis.x, j.axis.y, j.axis.z);
    if (!axis.allFinite()) throw ModelError(jw + "non-finite axis");
    const double axis_norm = axis.stableNorm();  // no overflow for huge components (1e300)
    if (!(axis_norm > 1e-9)) throw ModelError(jw + "zero axis");
    axis /= axis_norm;
    const bool prismatic = j.type == urdf::Joint::PRISMATIC;

    // KDL's Joint(origin, axis, type) takes the origin and axis in the segment's root frame (the parent link
    // frame); the segment pose is then joint.pose(q) * f_tip = f_origin * motion(axis, q).
    const Eigen::Vector3d axis_parent = Ro * axis;
    m->chain.addSegment(KDL::Segment(
        j.child_link_name,
        KDL::Joint(j.name, KDL::Vector(po.x(), po.y(), po.z()),
                   KDL::Vector(axis_parent.x(), axis_parent.y(), axis_parent.z()),
                   prismatic ? KDL::Joint::TransAxis : KDL::Joint::RotAxis),
        f_origin));

    m->steps.push_back(Step{acc_R, acc_p, axis, prismatic});
    acc_R.setIdentity();
    acc_p.setZero();
    m->joint_names.push_back(j.name);

    double lo = -kInf, hi = kInf, vel = kInf;
    if (j.limits) {
      if (j.type != urdf::Joint::CONTINUOUS) {
        lo = j.limits->lower;
        hi = j.limits->upper;
      }
      if (j.limits->velocity != 0.0) vel = j.limits->velocity;
      if (std::isnan(lo) || std::isnan(hi) || std::isnan(vel)) throw ModelError(jw + "NaN limit");
      if (lo > hi) throw ModelError(jw + "lower limit > upper limit");
      if (vel < 0.0) throw ModelError(jw + "negative velocity limit");
    } else if (j.type != urdf::Joint::CONTINUOUS) {
      throw ModelError(jw + "revolute / prismatic joint without limits");  // urdfdom already rejects this
    }
    lower.push_back(lo);
    upper.push_back(hi);
    velocity.push_back(vel);
  }
  m->tip_R = acc_R;
  m->tip_p = acc_p;
  const auto n = static_cast<Eigen::Index>(lower.size());
  m->limits.lower = Eigen::Map<const Eigen::VectorXd>(lower.data(), n);
  m->limits.upper = Eigen::Map<const Eigen::VectorXd>(upper.data(), n);
  m->limits.velocity = Eigen::Map<const Eigen::VectorXd>(velocity.data(), n);
  return m;
}

void check_q(const RobotModel& m, const Eigen::Ref<const Eigen::VectorXd>& q) {
  if (q.size() != static_cast<Eigen::Index>(m.steps.size())) {
    throw ShapeError("robot: q has " + std::to_string(q.size()) + " entries, the chain has " +
                     std::to_string(m.steps.size()) + " joints");
  }
}

}  // namespace
}  // namespace detail

Robot::Robot(std::shared_ptr<const detail::RobotModel> model) : model_(std::move(model)) {}

Robot Robot::from_urdf_file(const std::string& path, const std::string& base, const std::string& tip) {
  if (path.find('\0') != std::string::npos) throw IoError("URDF: the path contains a NUL character");
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw IoError("URDF '" + path + "': is a directory");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError("URDF '" + path + "': cannot open file");
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) throw IoError("URDF '" + path + "': read error");
  return Robot(detail::build(ss.str(), base, tip, "'" + path + "'"));
}

Robot Robot::from_urdf_string(const std::string& xml, const std::string& base, const std::string& tip) {
  return Robot(detail::build(xml, base, tip, "(string)"));
}

int Robot::dof() const { return static_cast<int>(model_->steps.size()); }
const std::vector<std::string>& Robot::joint_names() const { return model_->joint_names; }
const JointLimits& Robot::limits() const { return model_->limits; }
const KDL::Chain& Robot::chain() const { return model_->chain; }
const std::string& Robot::base_link() const { return model_->base; }
const std::string& Robot::tip_link() const { return model_->tip; }

Eigen::Matrix4d Robot::fk(const Eigen::VectorXd& q) const {
  detail::check_q(*model_, q);
  if (!q.allFinite()) throw DomainError("robot: q is not finite");
  Eigen::Matrix4d pose;
  detail::forward<Eigen::Matrix<double, 6, Eigen::Dynamic>>(*model_, q, pose, nullptr);
  return pose;
}

Eigen::Matrix<double, 6, Eigen::Dynamic> Robot::jacobian(const Eigen::VectorXd& q) const {
  detail::check_q(*model_, q);
  if (!q.allFinite()) throw DomainError("robot: q is not finite");
  Eigen::Matrix<double, 6, Eigen::Dynamic> jac(6, dof());
  Eigen::Matrix4d pose;
  detail::forward(*model_, q, pose, &jac);
  return jac;
}

Kinematics::Kinematics(const Robot& robot) : model_(robot.model_) {}

int Kinematics::dof() const { return static_cast<int>(model_->steps.size()); }

void Kinematics::fk(const Eigen::Ref<const Eigen::VectorXd>& q, Eigen::Matrix4d& pose) {
  detail::check_q(*model_, q);
  detail::forward<Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>>>(*model_, q, pose, nullptr);
}

void Kinematics::fk_and_jacobian(const Eigen::Ref<const Eigen::VectorXd>& q, Eigen::Matrix4d& pose,
                                 Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>> jac) {
  detail::check_q(*model_, q);
  if (jac.cols() != q.size()) {
    throw ShapeError("robot: Jacobian has " + std::to_string(jac.cols()) + " columns, the chain has " +
                     std::to_string(q.size()) + " joints");
  }
  detail::forward(*model_, q, pose, &jac);
}

}  // namespace liesvf
