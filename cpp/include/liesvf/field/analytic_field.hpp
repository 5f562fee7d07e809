#pragma once
// An analytic, globally stable SE(3) task-space field, used to test the controller without a learned model:
//   p_dot = -k_p (p - p_H),   omega = -k_r R_H Log(R_H^T R)
// (the output convention [p_dot; omega_world] of docs/conventions.md). With this omega the chart rotation
// z_r = Log(R_H^T R) obeys z_r_dot = -k_r z_r exactly (R_H^T omega = -k_r z_r is parallel to z_r, so
// J_l(z_r)^-1 leaves it unchanged): both errors decay as exp(-k t) along straight lines in the chart.
//
// Also holds the small helpers the controller side needs (rotation vector and angle, rigid-transform check);
// header-only, allocation-free.
#include <Eigen/Core>
#include <algorithm>
#include <cmath>
#include <string>

#include "liesvf/errors.hpp"
#include "liesvf/field/task_field.hpp"
#include "liesvf/lie/so3.hpp"

namespace liesvf {
namespace detail {

/// Rotation angle of R in [0, pi], from atan2 (accurate at both ends, unlike acos of the trace).
inline double rotation_angle(const Eigen::Matrix3d& R) noexcept {
  const Eigen::Vector3d a(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  return std::atan2(0.5 * a.norm(), 0.5 * (R.trace() - 1.0));
}

/// SO(3) Log (rotation vector), principal value (docs/conventions.md): the team's so3::log.
inline Eigen::Vector3d so3_log(const Eigen::Matrix3d& R) noexcept { return so3::log(R); }

/// Throws DomainError unless H is finite, its rotation orthonormal with det +1 (to 1e-6) and its last row 0 0 0 1.
inline void check_rigid(const Eigen::Matrix4d& H, const std::string& what) {
  const Eigen::Matrix3d R = H.topLeftCorner<3, 3>();
  const bool ok = H.allFinite() && (R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() < 1e-6 &&
                  std::abs(R.determinant() - 1.0) < 1e-6 && H(3, 0) == 0.0 && H(3, 1) == 0.0 && H(3, 2) == 0.0 &&
                  H(3, 3) == 1.0;
  if (!ok) throw DomainError(what + " is not a rigid transform (finite, R^T R = I, det R = 1, last row 0 0 0 1)");
}

}  // namespace detail

/// p_dot = -gain_pos (p - p_H), omega = -gain_rot R_H Log(R_H^T R). Real-time safe (no allocation, noexcept).
class LogLinearField : public TaskSpaceField {
 public:
  /// Throws DomainError if a gain is negative or not finite, or the target is not a rigid transform.
  LogLinearField(double gain_pos, double gain_rot, const Eigen::Matrix4d& target = Eigen::Matrix4d::Identity())
      : gain_pos_(gain_pos), gain_rot_(gain_rot), target_(target) {
    if (!(std::isfinite(gain_pos) && gain_pos >= 0.0 && std::isfinite(gain_rot) && gain_rot >= 0.0))
      throw DomainError("LogLinearField: gains must be finite and >= 0");
    detail::check_rigid(target, "LogLinearField: target");
  }

  bool twist(const Eigen::Matrix4d& pose, const Eigen::Matrix4d& target, Vector6d& out) noexcept override {
    const Eigen::Matrix3d R_H = target.topLeftCorner<3, 3>();
    const Eigen::Matrix3d R_rel = R_H.transpose() * pose.topLeftCorner<3, 3>();
    out.head<3>() = -gain_pos_ * (pose.topRightCorner<3, 1>() - target.topRightCorner<3, 1>());
    out.tail<3>() = -gain_rot_ * (R_H * detail::so3_log(R_rel));
    return out.allFinite();
  }

  Eigen::Matrix4d default_target() const override { return target_; }
  double gain_pos() const { return gain_pos_; }
  double gain_rot() const { return gain_rot_; }

 private:
  double gain_pos_, gain_rot_;
  Eigen::Matrix4d target_;
};

}  // namespace liesvf
