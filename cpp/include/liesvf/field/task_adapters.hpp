#pragma once
// The learned fields as the controller's TaskSpaceField (liesvf/field/task_field.hpp): an SE(3) field drives the
// tool pose directly, an SE(2) field a planar arm through the projection of the 4x4 pose onto SE(2).
#include <Eigen/Core>
#include <memory>

#include "liesvf/field/task_field.hpp"
#include "liesvf/field/vector_field.hpp"

namespace liesvf {

/// What both adapters hold: a (shared) copy of the model and one Workspace, so one adapter serves one thread.
class LearnedFieldAdapter : public TaskSpaceField {
 public:
  const VectorField& field() const noexcept { return field_; }

 protected:
  /// Throws ModelError unless field.group() == group (`adapter` names the adapter in the message).
  LearnedFieldAdapter(const VectorField& field, Group group, const char* adapter);
  VectorField field_;
  VectorField::Workspace ws_;
  VectorField::Vector v_;
};

/// SE(3) field as the controller's TaskSpaceField: twist(pose, target) = the field's velocity [p_dot; omega]
/// towards `target` (which need not be the stored one). twist() never throws or allocates; it returns false for a
/// non-rigid or non-finite pose/target or a non-finite twist.
class SE3FieldAdapter final : public LearnedFieldAdapter {
 public:
  /// Throws ModelError unless field.group() == Group::SE3.
  explicit SE3FieldAdapter(const VectorField& field);
  bool twist(const Eigen::Matrix4d& pose, const Eigen::Matrix4d& target, Vector6d& out) noexcept override;
  Eigen::Matrix4d default_target() const override;
};

/// SE(2) field as the controller's TaskSpaceField, for a planar arm moving in the base frame's x-y plane.
/// The 4x4 pose (and target) is projected onto SE(2) (docs/conventions.md, "SE(2) fields on a 3-D arm"):
/// (x, y) = the translation's first two entries (z is ignored), yaw = atan2(R(1,0), R(0,0)) (the heading of the
/// tool's x axis projected onto the plane; any tilt out of the plane is ignored, not refused). The twist is the
/// field's velocity [x_dot, y_dot, theta_dot] placed as [x_dot, y_dot, 0; 0, 0, theta_dot] = [p_dot; omega_world].
/// twist() never throws or allocates; it returns false for a non-finite or non-rigid (4x4) pose/target, a
/// degenerate heading (the tool's x axis along z), or a non-finite twist.
class SE2FieldAdapter final : public LearnedFieldAdapter {
 public:
  /// Throws ModelError unless field.group() == Group::SE2.
  explicit SE2FieldAdapter(const VectorField& field);
  bool twist(const Eigen::Matrix4d& pose, const Eigen::Matrix4d& target, Vector6d& out) noexcept override;
  /// The stored SE(2) target lifted to 4x4 (rotation about z, z = 0).
  Eigen::Matrix4d default_target() const override;
  /// The projection onto SE(2) used by twist(); false (and `out` untouched) for a pose twist() refuses.
  static bool project(const Eigen::Matrix4d& pose, Eigen::Matrix3d& out) noexcept;
};

/// The controller's view of a field: an SE3FieldAdapter for SE(3), an SE2FieldAdapter for SE(2). Throws
/// ModelError for other groups.
std::shared_ptr<TaskSpaceField> make_task_field(const VectorField& field);

}  // namespace liesvf
