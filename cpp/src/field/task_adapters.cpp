// The learned fields as the controller's TaskSpaceField: the SE(3) and SE(2) adapters and make_task_field
// (cpp/include/liesvf/field/task_adapters.hpp). Only the public VectorField API is used.
#include "liesvf/field/task_adapters.hpp"

#include <cmath>
#include <memory>
#include <string>

#include "liesvf/errors.hpp"
#include "liesvf/lie/se3.hpp"

namespace liesvf {

namespace {
/// f, or ModelError naming the adapter and the group it needs.
const VectorField& require_group(const VectorField& f, Group g, const char* adapter) {
  if (f.group() != g)
    throw ModelError(std::string(adapter) + ": needs an " + group_name(g) + " field, got " + group_name(f.group()));
  return f;
}
}  // namespace

LearnedFieldAdapter::LearnedFieldAdapter(const VectorField& field, Group group, const char* adapter)
    : field_(require_group(field, group, adapter)), ws_(field_), v_(field_.velocity_dim()) {}

// ---------------------------------------------------------------------------------------------------------------
// SE(3) adapter

SE3FieldAdapter::SE3FieldAdapter(const VectorField& field)
    : LearnedFieldAdapter(field, Group::SE3, "SE3FieldAdapter") {}

bool SE3FieldAdapter::twist(const Eigen::Matrix4d& pose, const Eigen::Matrix4d& target, Vector6d& out) noexcept {
  if (!field_.try_velocity(ws_, pose, target, v_)) return false;
  out = v_.head<6>();
  return true;
}

Eigen::Matrix4d SE3FieldAdapter::default_target() const { return field_.target(); }

// ---------------------------------------------------------------------------------------------------------------
// SE(2) adapter

SE2FieldAdapter::SE2FieldAdapter(const VectorField& field)
    : LearnedFieldAdapter(field, Group::SE2, "SE2FieldAdapter") {}

bool SE2FieldAdapter::project(const Eigen::Matrix4d& pose, Eigen::Matrix3d& out) noexcept {
  if (!se3::is_valid(pose)) return false;  // finite, rotation block orthonormal with det 1, bottom row 0 0 0 1
  const Eigen::Matrix3d R = pose.topLeftCorner<3, 3>();
  const double h = std::hypot(R(0, 0), R(1, 0));
  if (!(h > 1e-9)) return false;  // the tool's x axis is along z: no heading in the plane
  const double c = R(0, 0) / h, s = R(1, 0) / h;
  out << c, -s, pose(0, 3), s, c, pose(1, 3), 0.0, 0.0, 1.0;
  return true;
}

bool SE2FieldAdapter::twist(const Eigen::Matrix4d& pose, const Eigen::Matrix4d& target, Vector6d& out) noexcept {
  Eigen::Matrix3d x, h;
  if (!project(pose, x) || !project(target, h)) return false;
  if (!field_.try_velocity(ws_, x, h, v_)) return false;
  out << v_(0), v_(1), 0.0, 0.0, 0.0, v_(2);
  return true;
}

Eigen::Matrix4d SE2FieldAdapter::default_target() const {
  const Eigen::MatrixXd& t = field_.target();
  Eigen::Matrix4d H = Eigen::Matrix4d::Identity();
  H.topLeftCorner<2, 2>() = t.topLeftCorner(2, 2);
  H(0, 3) = t(0, 2);
  H(1, 3) = t(1, 2);
  return H;
}

std::shared_ptr<TaskSpaceField> make_task_field(const VectorField& field) {
  switch (field.group()) {
    case Group::SE3: return std::make_shared<SE3FieldAdapter>(field);
    case Group::SE2: return std::make_shared<SE2FieldAdapter>(field);
    default:
      throw ModelError(std::string("task-space field: needs an SE3 or SE2 field, got ") + group_name(field.group()));
  }
}

}  // namespace liesvf
