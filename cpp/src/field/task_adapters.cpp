// The learned fields as the controller's TaskSpaceField: the SE(3) and SE(2) adapters and make_task_field
// (cpp/include/liesvf/field/task_adapters.hpp). Only the public VectorField API is used.
#include "liesvf/field/task_adapters.hpp"

#include <cmath>
#include <memory>
#include <string>

#include "liesvf/errors.hpp"
#include "liesvf/lie/se3.hpp"

namespace liesvf {

// ---------------------------------------------------------------------------------------------------------------
// SE(3) adapter

namespace {
const VectorField& require_se3(const VectorField& f) {
  if (f.group() != Group::SE3)
    throw ModelError(std::string("task-space field: needs an SE3 field, got ") + group_name(f.group()));
  return f;
}
}  // namespace

SE3FieldAdapter::SE3FieldAdapter(const VectorField& field) : field_(require_se3(field)), ws_(field_), v_(6) {}

bool SE3FieldAdapter::twist(const Eigen::Matrix4d& pose, const Eigen::Matrix4d& target, Vector6d& out) noexcept {
  if (!field_.try_velocity(ws_, pose, target, v_)) return false;
  out = v_.head<6>();
  return true;
}

Eigen::Matrix4d SE3FieldAdapter::default_target() const { return field_.target(); }

// ---------------------------------------------------------------------------------------------------------------
// SE(2) adapter

namespace {
const VectorField& require_se2(const VectorField& f) {
  if (f.group() != Group::SE2)
    throw ModelError(std::string("SE2FieldAdapter: needs an SE2 field, got ") + group_name(f.group()));
  return f;
}
}  // namespace

SE2FieldAdapter::SE2FieldAdapter(const VectorField& field) : field_(require_se2(field)), ws_(field_), v_(3) {}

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
