// The public VectorField API on one pose (cpp/include/liesvf/field/vector_field.hpp): the accessors, the
// validating entry points and the real-time try_velocity, over the kernels of field_kernels.hpp; and the
// Workspace's layout. Loading is loader.cpp's, batches are batch.cpp's.
#include <string>
#include <utility>

#include "chart.hpp"
#include "field_kernels.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/lie/lie.hpp"

namespace liesvf {

using detail::Fault;
using detail::FieldKernels;
using detail::FieldModel;
using detail::Frame;
using detail::checked_frame;
using detail::check_pose;
using detail::chart_impl;
using detail::make_frame;
using detail::throw_if_bad;

// ---------------------------------------------------------------------------------------------------------------
// the workspace

// Workspace: jac_[k] is [H_k x (d+1)]: column 0 the activation of hidden layer k, columns 1..d its Jacobian
// d act_k / d u. One matrix per layer so that one pass over W_k serves all d+1 columns.
// A spline file's workspace is SplineKernels' (spline_flow.hpp).
void FieldKernels::size_workspace(const FieldModel& m, Workspace& ws) {
  ws.speed_act_.clear();
  for (std::size_t k = 0; k + 1 < m.speed_W.size(); ++k) ws.speed_act_.emplace_back(Eigen::VectorXd::Zero(m.speed_W[k].rows()));
  if (m.flow == FlowType::Spline) return SplineKernels::size_workspace(m.spline, ws);
  ws.jac_.clear();
  for (int h : m.hidden) ws.jac_.emplace_back(Eigen::MatrixXd::Zero(h, m.d + 1));
}

bool FieldKernels::fits(const FieldModel& m, const Workspace& ws) noexcept {
  const std::size_t speed_hidden = m.speed_W.empty() ? 0 : m.speed_W.size() - 1;
  if (ws.speed_act_.size() != speed_hidden) return false;
  for (std::size_t k = 0; k < speed_hidden; ++k)
    if (ws.speed_act_[k].size() != m.speed_W[k].rows()) return false;
  if (m.flow == FlowType::Spline) return SplineKernels::fits(m.spline, ws);
  if (ws.jac_.size() != m.hidden.size()) return false;
  for (std::size_t k = 0; k < m.hidden.size(); ++k)
    if (ws.jac_[k].rows() != m.hidden[k] || ws.jac_[k].cols() != m.d + 1) return false;
  return true;
}

// ---------------------------------------------------------------------------------------------------------------
// public API

VectorField::Workspace::Workspace(const VectorField& field) { FieldKernels::size_workspace(*field.m_, *this); }

VectorField::VectorField(std::shared_ptr<const FieldModel> model) : m_(std::move(model)) {}

Group VectorField::group() const noexcept { return m_->group; }
int VectorField::dim() const noexcept { return m_->d; }
int VectorField::velocity_dim() const noexcept { return m_->m; }
int VectorField::position_dim() const noexcept { return m_->np; }
int VectorField::pose_rows() const noexcept { return m_->rows; }
int VectorField::pose_cols() const noexcept { return m_->cols; }
const Eigen::MatrixXd& VectorField::target() const noexcept { return m_->target; }
int VectorField::steps() const noexcept { return m_->steps; }
double VectorField::dt() const noexcept { return m_->dt; }
const std::vector<int>& VectorField::hidden() const noexcept { return m_->hidden; }
FlowType VectorField::flow_type() const noexcept { return m_->flow; }
int VectorField::flow_layers() const noexcept {
  return m_->flow == FlowType::Spline ? static_cast<int>(m_->spline.layers.size()) : m_->steps;
}
int VectorField::spline_bins() const noexcept { return m_->spline.bins; }
const ConditioningBounds& VectorField::conditioning() const noexcept { return m_->conditioning; }
double VectorField::kappa() const noexcept { return m_->kappa_min; }
const Vector& VectorField::latent_rates() const noexcept { return m_->kappa; }
double VectorField::latent_speed() const noexcept { return m_->latent_speed; }
bool VectorField::has_speed_factor() const noexcept { return !m_->speed_W.empty(); }
const std::array<double, 2>& VectorField::speed_range() const noexcept { return m_->speed_range; }
double VectorField::psi_scale() const noexcept { return m_->s; }
double VectorField::gamma() const noexcept { return m_->gamma; }
double VectorField::lipschitz_alpha() const noexcept { return m_->lipschitz_alpha; }
const Vector& VectorField::chart_scale() const noexcept { return m_->D; }
const std::map<std::string, std::string>& VectorField::metadata() const noexcept { return m_->metadata; }

void VectorField::check_workspace(const Workspace& ws) const {
  if (!FieldKernels::fits(*m_, ws)) throw ShapeError("VectorField: the workspace was made for a field of other layer sizes");
}

namespace {
Vector checked_tangent(const FieldModel& m, const VectorField::VectorRef& v, const char* what) {
  if (v.size() != m.d)
    throw ShapeError(std::string(what) + ": expected " + std::to_string(m.d) + " coordinates, got " +
                     std::to_string(v.size()));
  if (!lie::all_finite(v)) throw DomainError(std::string(what) + ": contains NaN or inf");
  return Vector(v);
}
}  // namespace

Vector VectorField::chart(const PoseRef& pose) const {
  throw_if_bad(*m_, check_pose(*m_, pose), "pose");
  Vector z;
  chart_impl(*m_, pose, m_->frame, z);
  return z;
}

Vector VectorField::chart(const PoseRef& pose, const PoseRef& target) const {
  const Frame f = checked_frame(*m_, target);
  throw_if_bad(*m_, check_pose(*m_, pose), "pose");
  Vector z;
  chart_impl(*m_, pose, f, z);
  return z;
}

namespace {
// The throwing latent / velocity at a checked frame (the stored target's, or one given), shared by both overloads.
Vector checked_latent(const FieldModel& m, VectorField::Workspace& ws, const PoseRef& pose, const Frame& f) {
  throw_if_bad(m, check_pose(m, pose), "pose");
  Vector y;
  FieldKernels::latent(m, ws, pose, f, y);
  return y;
}
Vector checked_velocity(const FieldModel& m, VectorField::Workspace& ws, const PoseRef& pose, const Frame& f) {
  throw_if_bad(m, check_pose(m, pose), "pose");
  Vector v;
  FieldKernels::velocity(m, ws, pose, f, v);
  // Finite input can still overflow (a pose ~1e308 m away): never hand out a silent inf/NaN.
  if (!v.allFinite()) throw DomainError("field: the velocity at this pose is not finite (pose too far away?)");
  return v;
}
}  // namespace

Vector VectorField::latent(Workspace& ws, const PoseRef& pose) const {
  check_workspace(ws);
  return checked_latent(*m_, ws, pose, m_->frame);
}

Vector VectorField::latent(Workspace& ws, const PoseRef& pose, const PoseRef& target) const {
  check_workspace(ws);
  const Frame f = checked_frame(*m_, target);
  return checked_latent(*m_, ws, pose, f);
}

double VectorField::potential(Workspace& ws, const PoseRef& pose) const { return 0.5 * latent(ws, pose).squaredNorm(); }

double VectorField::potential(Workspace& ws, const PoseRef& pose, const PoseRef& target) const {
  return 0.5 * latent(ws, pose, target).squaredNorm();
}

Vector VectorField::velocity(Workspace& ws, const PoseRef& pose) const {
  check_workspace(ws);
  return checked_velocity(*m_, ws, pose, m_->frame);
}

Vector VectorField::velocity(Workspace& ws, const PoseRef& pose, const PoseRef& target) const {
  check_workspace(ws);
  const Frame f = checked_frame(*m_, target);
  return checked_velocity(*m_, ws, pose, f);
}

Matrix VectorField::flow_jacobian(Workspace& ws, const PoseRef& pose) const {
  return flow_jacobian(ws, pose, m_->target);
}

Matrix VectorField::flow_jacobian(Workspace& ws, const PoseRef& pose, const PoseRef& target) const {
  const Vector z = chart(pose, target);
  check_workspace(ws);
  Vector f;
  Matrix J;
  FieldKernels::flow(*m_, ws, z.cwiseQuotient(m_->D), f, &J);
  return J;
}

Vector VectorField::chart_velocity(Workspace& ws, const VectorRef& z) const {
  check_workspace(ws);
  const Vector zz = checked_tangent(*m_, z, "chart_velocity: z");
  Vector zd;
  FieldKernels::chart_velocity(*m_, ws, zz, zd);
  return zd;
}

Vector VectorField::flow(Workspace& ws, const VectorRef& u, Matrix* jacobian) const {
  check_workspace(ws);
  const Vector uu = checked_tangent(*m_, u, "flow: u");
  Vector f;
  FieldKernels::flow(*m_, ws, uu, f, jacobian);
  return f;
}

Vector VectorField::inverse_flow(Workspace& ws, const VectorRef& f, double tol, int max_iter) const {
  check_workspace(ws);
  const Vector ff = checked_tangent(*m_, f, "inverse_flow: f");
  if (!(tol > 0) || max_iter < 1) throw DomainError("inverse_flow: tol must be > 0 and max_iter >= 1");
  Vector u;
  if (!FieldKernels::inverse_flow(*m_, ws, ff, tol, max_iter, u))
    throw DomainError("inverse_flow: the fixed-point iteration did not reach tol in max_iter iterations");
  return u;
}

bool VectorField::try_velocity(Workspace& ws, const PoseRef& pose, const PoseRef& target, Vector& out) const noexcept {
  if (!FieldKernels::fits(*m_, ws)) return false;
  if (check_pose(*m_, pose).fault != Fault::None || check_pose(*m_, target).fault != Fault::None) return false;
  const Frame f = make_frame(*m_, target);
  FieldKernels::velocity(*m_, ws, pose, f, out);
  return lie::all_finite(out);
}

}  // namespace liesvf
