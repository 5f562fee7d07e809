#pragma once
// The interface between a task-space field and the controller. A TaskSpaceField maps the tool pose (4x4, base
// frame) and a target pose to the commanded twist [p_dot; omega_world] (docs/conventions.md). It must not allocate
// and must not throw: it returns false when it cannot produce a finite twist (the controller then faults).
#include <Eigen/Core>

namespace liesvf {

using Vector6d = Eigen::Matrix<double, 6, 1>;

class TaskSpaceField {
 public:
  virtual ~TaskSpaceField() = default;
  /// Real-time safe: no allocation, no exception. Returns false if the twist is not finite.
  virtual bool twist(const Eigen::Matrix4d& pose, const Eigen::Matrix4d& target, Vector6d& out) noexcept = 0;
  /// The field's own default target (e.g. the one it was trained for).
  virtual Eigen::Matrix4d default_target() const = 0;
};

}  // namespace liesvf
