#pragma once
// A serial robot chain read from a URDF (urdfdom), between a base link and a tip link.
//
// Conventions (docs/conventions.md):
// - fk(q): the pose of the tip link frame in the base link frame, a 4x4 homogeneous matrix.
// - jacobian(q): the 6 x n geometric Jacobian [v; w] of the tip frame's origin, both rows expressed in the base
//   frame (linear first), i.e. KDL's ChainJntToJacSolver convention: [p_dot; omega_base] = J(q) q_dot. This is
//   the velocity convention of the SE(3) fields (docs/conventions.md, "Poses, frames and velocities").
// - Joint origins follow URDF: xyz + rpy with R = Rz(yaw) Ry(pitch) Rx(roll); the axis is given in the joint
//   frame (= the child link frame) and normalised here.
// - q holds one entry per movable joint (revolute, continuous, prismatic), ordered from base to tip; fixed joints
//   are folded into the neighbouring transforms. Floating and planar joints are rejected.
//
// Robot is an immutable model (cheap to copy: the data is shared). Kinematics is a per-thread workspace over a
// Robot (Pinocchio-style model/data) whose fk / fk_and_jacobian allocate nothing and are real-time safe.
#include <Eigen/Core>
#include <kdl/chain.hpp>
#include <memory>
#include <string>
#include <vector>

namespace liesvf {

/// Joint limits, one entry per movable joint (Robot::joint_names order). Units: rad, m, rad/s, m/s.
/// Continuous joints: lower = -inf, upper = +inf. No velocity limit given (absent, or velocity="0", which URDF
/// exporters write for "unspecified"): velocity = +inf.
struct JointLimits {
  Eigen::VectorXd lower, upper, velocity;
};

namespace detail {
struct RobotModel;  // the immutable data shared by Robot copies and Kinematics workspaces (robot.cpp)
}

class Robot {
 public:
  /// Throws IoError (file cannot be read), FormatError (not a parsable URDF, including nan/inf numbers, which
  /// urdfdom rejects), ModelError (base/tip link missing or equal, base not an ancestor of tip, a floating /
  /// planar / mimic joint on the chain, a zero or non-finite axis, lower > upper, negative velocity limit).
  static Robot from_urdf_file(const std::string& path, const std::string& base, const std::string& tip);
  /// As from_urdf_file, from the XML text.
  static Robot from_urdf_string(const std::string& xml, const std::string& base, const std::string& tip);

  int dof() const;
  const std::vector<std::string>& joint_names() const;
  const JointLimits& limits() const;
  /// The KDL chain base -> tip: one segment per joint on the path (fixed joints included), each segment's joint
  /// placed at the URDF joint origin, its tip frame the child link frame.
  const KDL::Chain& chain() const;
  const std::string& base_link() const;
  const std::string& tip_link() const;

  /// Convenience (allocates). Throws ShapeError if q.size() != dof(), DomainError if q is not finite.
  Eigen::Matrix4d fk(const Eigen::VectorXd& q) const;
  /// Convenience (allocates). Same checks as fk.
  Eigen::Matrix<double, 6, Eigen::Dynamic> jacobian(const Eigen::VectorXd& q) const;

 private:
  explicit Robot(std::shared_ptr<const detail::RobotModel> model);
  std::shared_ptr<const detail::RobotModel> model_;
  friend class Kinematics;
};

/// A per-thread workspace: construct it outside the control loop, then call fk / fk_and_jacobian from the loop.
/// It keeps the model alive (shared), so it may outlive the Robot it was made from. Not thread-safe: one per
/// thread. The calls check sizes only (ShapeError, before any work); q is not checked for finiteness (a NaN q
/// gives a NaN pose: the caller checks its output).
class Kinematics {
 public:
  explicit Kinematics(const Robot& robot);

  int dof() const;
  /// Tip pose in the base frame. No allocation.
  void fk(const Eigen::Ref<const Eigen::VectorXd>& q, Eigen::Matrix4d& pose);
  /// Tip pose and the 6 x dof Jacobian [v; w] (base frame, tip origin). jac must be 6 x dof. No allocation.
  void fk_and_jacobian(const Eigen::Ref<const Eigen::VectorXd>& q, Eigen::Matrix4d& pose,
                       Eigen::Ref<Eigen::Matrix<double, 6, Eigen::Dynamic>> jac);

 private:
  std::shared_ptr<const detail::RobotModel> model_;
};

}  // namespace liesvf
