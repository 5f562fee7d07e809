// ModulatedField: the learned field's tool-point velocity modulated near a scene's obstacles
// (cpp/include/liesvf/field/modulated_field.hpp states the rule and what it guarantees).
#include "liesvf/field/modulated_field.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <utility>

#include "chart.hpp"
#include "field_model.hpp"
#include "liesvf/errors.hpp"
#include "rollout_batch.hpp"

namespace liesvf {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// The tool point of a pose: SE3 the translation, SE2 (x, y, 0), S2 the unit vector.
Eigen::Vector3d tool_point(Group g, const PoseRef& pose) noexcept {
  switch (g) {
    case Group::SE3:
      return pose.block<3, 1>(0, 3);
    case Group::SE2:
      return Eigen::Vector3d(pose(0, 2), pose(1, 2), 0.0);
    case Group::S2:
      return pose.col(0).head<3>();
    default:
      return Eigen::Vector3d::Constant(kNaN);
  }
}

// The part of a velocity that moves the tool point (SE3 p_dot, SE2 (x_dot, y_dot, 0), S2 the tangent vector),
// and writing it back.
Eigen::Vector3d tool_velocity(Group g, const Vector& v) noexcept {
  if (g == Group::SE2) return Eigen::Vector3d(v(0), v(1), 0.0);
  return v.head<3>();
}
void set_tool_velocity(Group g, const Eigen::Vector3d& u, Vector& v) noexcept {
  if (g == Group::SE2) {
    v(0) = u.x();
    v(1) = u.y();
  } else {
    v.head<3>() = u;
  }
}

struct Active {
  double d;            // clearance, clamped at 0
  Eigen::Vector3d n;   // unit normal in the tool's directions of motion
};

// The clearance at the tool point p and, with v, the modulation of the tool velocity v (the header's rule).
double modulate_point(Group g, const Scene& scene, const ModulationOptions& o, const Eigen::Vector3d& p,
                      Eigen::Vector3d* v) noexcept {
  if (!p.allFinite()) return kNaN;
  const double offset = scene.margin() + o.tool_radius;
  double clearance = std::numeric_limits<double>::infinity();
  std::array<Active, ModulatedField::kMaxActive> active;
  int count = 0;
  for (std::size_t k = 0; k < scene.size(); ++k) {
    Eigen::Vector3d n;
    const double d = scene.obstacle_distance(k, p, n) - offset;
    clearance = std::min(clearance, d);
    if (!v || !(d < o.influence)) continue;
    // Only the directions the tool moves in: the plane (SE2), the tangent plane (S2).
    if (g == Group::SE2) n.z() = 0.0;
    if (g == Group::S2) n -= n.dot(p) * p;
    const double norm = n.norm();
    if (!(norm > 1e-12)) continue;  // moving the tool does not change this distance to first order
    const Active a{std::max(d, 0.0), n / norm};
    if (count < ModulatedField::kMaxActive) {
      active[count++] = a;
    } else {  // keep the nearest kMaxActive
      auto far = std::max_element(active.begin(), active.end(),
                                  [](const Active& x, const Active& y) { return x.d < y.d; });
      if (a.d < far->d) *far = a;
    }
  }
  if (!v || count == 0) return clearance;
  for (int i = 0; i < count; ++i) {
    const double di = active[i].d;
    double omega = 1.0;
    if (di > 0) {
      for (int j = 0; j < count && omega > 0; ++j)
        if (j != i) omega *= active[j].d / (active[j].d + di);
    }
    const double s = 1.0 - di / o.influence;
    const double w = omega * s * s;
    const double a = active[i].n.dot(*v);
    if (a < 0) *v -= (w * a) * active[i].n;
  }
  return clearance;
}

std::string describe_nearest(const Scene& scene, const Eigen::Vector3d& p) {
  Eigen::Vector3d grad;
  std::size_t nearest = Scene::npos;
  scene.distance(p, grad, &nearest);
  if (nearest == Scene::npos) return "an obstacle";
  std::ostringstream s;
  s << "obstacle " << nearest << " (" << obstacle_type_name(scene.obstacle(nearest)) << ")";
  return s.str();
}

}  // namespace

ModulatedField::ModulatedField(VectorField field, Scene scene, ModulationOptions options)
    : field_(std::move(field)), scene_(std::move(scene)), options_(options) {
  const Group g = field_.group();
  if (g != Group::SE3 && g != Group::SE2 && g != Group::S2)
    throw ModelError(std::string("modulation: a field on ") + group_name(g) +
                     " has no position to keep from obstacles (SE2, SE3 and S2 have)");
  if (!(std::isfinite(options_.tool_radius) && options_.tool_radius >= 0))
    throw DomainError("modulation: tool_radius must be finite and >= 0, got " + std::to_string(options_.tool_radius));
  if (!(std::isfinite(options_.influence) && options_.influence > 0))
    throw DomainError("modulation: influence must be finite and > 0, got " + std::to_string(options_.influence));
  target_clearance_ = check_target(field_.target(), "the field's target");
}

double ModulatedField::check_target(const PoseRef& target, const char* what) const {
  detail::throw_if_bad(*field_.m_, detail::check_pose(*field_.m_, target), std::string("modulation: ") + what);
  const double c = unchecked_clearance(target);
  if (!(c > 0)) {
    std::ostringstream s;
    s << "modulation: " << what << " lies within the margin of "
      << describe_nearest(scene_, tool_point(field_.group(), target)) << " (clearance " << c << " m with margin "
      << scene_.margin() << " m and tool radius " << options_.tool_radius << " m): it cannot be reached";
    throw ModelError(s.str());
  }
  return c;
}

double ModulatedField::unchecked_clearance(const PoseRef& pose) const noexcept {
  return modulate_point(field_.group(), scene_, options_, tool_point(field_.group(), pose), nullptr);
}

double ModulatedField::clearance(const PoseRef& pose) const {
  detail::throw_if_bad(*field_.m_, detail::check_pose(*field_.m_, pose), "modulation: pose");
  return unchecked_clearance(pose);
}

double ModulatedField::modulate(const PoseRef& pose, Vector& v) const noexcept {
  const Group g = field_.group();
  Eigen::Vector3d u = tool_velocity(g, v);
  const double c = modulate_point(g, scene_, options_, tool_point(g, pose), &u);
  if (std::isnan(c)) {
    v.setConstant(kNaN);  // nothing moves on a pose that is not one
    return c;
  }
  set_tool_velocity(g, u, v);
  return c;
}

Vector ModulatedField::velocity(VectorField::Workspace& ws, const PoseRef& pose) const {
  Vector v = field_.velocity(ws, pose);
  modulate(pose, v);
  return v;
}

Vector ModulatedField::velocity(VectorField::Workspace& ws, const PoseRef& pose, const PoseRef& target) const {
  Vector v = field_.velocity(ws, pose, target);
  check_target(target, "the target");
  modulate(pose, v);
  return v;
}

RolloutResult ModulatedField::rollout(const double* poses, std::size_t batch, const RolloutOptions& opt) const {
  const detail::FieldModel& m = *field_.m_;
  return detail::rollout_batch(field_, m, m.frame, m.target, poses, batch, opt, this);
}

RolloutResult ModulatedField::rollout(const double* poses, std::size_t batch, const RolloutOptions& opt,
                                      const PoseRef& target) const {
  const detail::FieldModel& m = *field_.m_;
  const detail::Frame frame = detail::checked_frame(m, target);
  check_target(target, "the target");
  const Eigen::MatrixXd t = target;
  return detail::rollout_batch(field_, m, frame, t, poses, batch, opt, this);
}

}  // namespace liesvf
