#include "liesvf/control/controller.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "liesvf/errors.hpp"
#include "liesvf/field/analytic_field.hpp"  // detail::check_rigid

namespace liesvf {

const char* to_string(Fault fault) noexcept {
  switch (fault) {
    case Fault::None: return "none";
    case Fault::NotConfigured: return "not_configured";
    case Fault::StateSize: return "state_size";
    case Fault::StateNotFinite: return "state_not_finite";
    case Fault::StateStale: return "state_stale";
    case Fault::TargetStale: return "target_stale";
    case Fault::TimeInvalid: return "time_invalid";
    case Fault::FieldFailed: return "field_failed";
    case Fault::KinematicsFailed: return "kinematics_failed";
    case Fault::CommandNotFinite: return "command_not_finite";
  }
  return "unknown";
}

namespace {

void require(bool ok, const std::string& message) {
  if (!ok) throw DomainError("ControllerParams: " + message);
}
bool positive_or_inf(double x) { return !std::isnan(x) && x > 0.0; }

}  // namespace

VelocityController::VelocityController() = default;
VelocityController::~VelocityController() = default;

VelocityController::VelocityController(const Robot& robot, std::shared_ptr<TaskSpaceField> field,
                                       const ControllerParams& params) {
  configure(robot, std::move(field), params);
}

void VelocityController::configure(const Robot& robot, TaskSpaceField* field, const ControllerParams& params) {
  // Non-owning: an aliasing shared_ptr with no control block.
  configure(robot, std::shared_ptr<TaskSpaceField>(std::shared_ptr<TaskSpaceField>(), field), params);
}

void VelocityController::configure(const Robot& robot, std::shared_ptr<TaskSpaceField> field,
                                   const ControllerParams& params) {
  configured_ = false;
  if (!field) throw DomainError("VelocityController: field is null");
  const int n = robot.dof();
  if (n < 1 || n > kMaxDof)
    throw ModelError("VelocityController: the chain has " + std::to_string(n) + " joints; supported: 1.." +
                     std::to_string(kMaxDof));
  const JointLimits& lim = robot.limits();

  require(std::isfinite(params.damping) && params.damping >= 0.0, "damping must be finite and >= 0");
  require(std::isfinite(params.singular_threshold) && params.singular_threshold > 0.0,
          "singular_threshold must be finite and > 0");
  require(std::isfinite(params.nullspace_gain) && params.nullspace_gain >= 0.0, "nullspace_gain must be finite and >= 0");
  require(std::isfinite(params.limit_avoidance_gain) && params.limit_avoidance_gain >= 0.0,
          "limit_avoidance_gain must be finite and >= 0");
  require(std::isfinite(params.limit_avoidance_zone) && params.limit_avoidance_zone > 0.0 &&
              params.limit_avoidance_zone <= 0.5,
          "limit_avoidance_zone must be in (0, 0.5]");
  require(std::isfinite(params.velocity_scale) && params.velocity_scale > 0.0 && params.velocity_scale <= 1.0,
          "velocity_scale must be in (0, 1]");
  require(std::isfinite(params.position_margin) && params.position_margin >= 0.0,
          "position_margin must be finite and >= 0");
  require(std::isfinite(params.period) && params.period > 0.0, "period must be finite and > 0");
  require(positive_or_inf(params.state_timeout), "state_timeout must be > 0 (inf disables)");
  require(positive_or_inf(params.target_timeout), "target_timeout must be > 0 (inf disables)");
  require(positive_or_inf(params.max_linear_speed), "max_linear_speed must be > 0 (inf: unlimited)");
  require(positive_or_inf(params.max_angular_speed), "max_angular_speed must be > 0 (inf: unlimited)");
  if (params.home.size() != 0 && params.home.size() != n)
    throw ShapeError("ControllerParams: home has " + std::to_string(params.home.size()) + " entries, the robot " +
                     std::to_string(n) + " joints");
  require(params.home.allFinite(), "home must be finite");
  if (params.velocity_limits.size() != 0 && params.velocity_limits.size() != n)
    throw ShapeError("ControllerParams: velocity_limits has " + std::to_string(params.velocity_limits.size()) +
                     " entries, the robot " + std::to_string(n) + " joints");
  for (Eigen::Index i = 0; i < params.velocity_limits.size(); ++i)
    require(positive_or_inf(params.velocity_limits(i)), "velocity_limits must be > 0 (inf: unlimited)");

  params_ = params;
  n_ = n;
  limits_ = lim;
  vel_limit_ = (params.velocity_limits.size() ? params.velocity_limits : lim.velocity) * params.velocity_scale;
  lo_ = lim.lower.array() + params.position_margin;
  hi_ = lim.upper.array() - params.position_margin;
  home_.resize(n);
  band_lo_.resize(n);
  band_hi_.resize(n);
  for (int i = 0; i < n; ++i) {
    require(lo_(i) <= hi_(i) || !std::isfinite(lim.upper(i) - lim.lower(i)),
            "position_margin leaves no room between the limits of joint " + robot.joint_names()[i]);
    // The repulsion's band edges; a joint without two finite limits gets none (r_i = 0 for every q).
    const double band = params.limit_avoidance_zone * (hi_(i) - lo_(i));
    const bool banded = std::isfinite(band);
    band_lo_(i) = banded ? lo_(i) + band : -std::numeric_limits<double>::infinity();
    band_hi_(i) = banded ? hi_(i) - band : std::numeric_limits<double>::infinity();
    if (params.home.size()) {
      home_(i) = params.home(i);
    } else {
      const bool finite = std::isfinite(lim.lower(i)) && std::isfinite(lim.upper(i));
      home_(i) = finite ? 0.5 * (lim.lower(i) + lim.upper(i)) : 0.0;
    }
  }

  const Eigen::Matrix4d initial_target = field->default_target();
  detail::check_rigid(initial_target, "VelocityController: field default target");
  field_ = std::move(field);
  kin_ = std::make_unique<Kinematics>(robot);

  J_.setZero(6, n);
  qdot_.setZero(n);
  z_.setZero(n);
  tmp_n_.setZero(n);
  locked_.setConstant(n, false);
  command_.setZero(n);
  A_.setZero();
  filter_.setZero();
  pose_ = target_ = initial_target;
  twist_.setZero();
  sigma_min_ = lambda_ = 0.0;
  limit_scale_ = 1.0;
  locked_count_ = 0;
  StampedPose t0;
  t0.pose = initial_target;  // stamp -inf: "never set"
  target_buffer_.reset(t0);
  fault_.store(Fault::None, std::memory_order_release);
  configured_ = true;
}

void VelocityController::set_target(const Eigen::Matrix4d& H, double stamp) {
  detail::check_rigid(H, "VelocityController::set_target: H");
  if (!std::isfinite(stamp)) throw DomainError("VelocityController::set_target: stamp must be finite");
  StampedPose t;
  t.pose = H;
  t.stamp = stamp;
  target_buffer_.write(t);
}

void VelocityController::set_target(const Eigen::Matrix4d& H) { set_target(H, monotonic_seconds()); }

bool VelocityController::fail(Fault reason) noexcept {
  Fault expected = Fault::None;
  fault_.compare_exchange_strong(expected, reason, std::memory_order_acq_rel);  // keep the first reason
  command_.setZero();
  return false;
}

void VelocityController::decompose() noexcept {
  A_.noalias() = J_ * J_.transpose();
  eig_.compute(A_);
  const auto& ev = eig_.eigenvalues();  // ascending
  const double eps = params_.singular_threshold, lmax2 = params_.damping * params_.damping;
  // Below this, a direction is treated as exactly singular (only matters with damping = 0).
  const double floor = 1e-12 * std::max(1.0, ev(5));
  for (int i = 0; i < 6; ++i) {
    const double s2 = std::max(ev(i), 0.0);
    const double l2 = s2 < eps * eps ? lmax2 * (1.0 - s2 / (eps * eps)) : 0.0;
    const double d = s2 + l2;
    filter_(i) = d > floor ? 1.0 / d : 0.0;
    if (i == 0) lambda_ = std::sqrt(l2);
  }
}

void VelocityController::apply_pinv(const Vector6d& x, JointVector& out) noexcept {
  tmp6_.noalias() = eig_.eigenvectors().transpose() * x;
  tmp6_.array() *= filter_.array();
  const Vector6d y = eig_.eigenvectors() * tmp6_;
  out.noalias() = J_.transpose() * y;
}

void VelocityController::solve(const Eigen::Ref<const Eigen::VectorXd>& q) noexcept {
  apply_pinv(twist_, qdot_);
  if (params_.nullspace_gain > 0.0 || params_.limit_avoidance_gain > 0.0) {
    for (int i = 0; i < n_; ++i) {
      const double repulsion = std::max(0.0, band_lo_(i) - q(i)) - std::max(0.0, q(i) - band_hi_(i));
      z_(i) = locked_(i) ? 0.0
                         : params_.nullspace_gain * (home_(i) - q(i)) + params_.limit_avoidance_gain * repulsion;
    }
    const Vector6d Jz = J_ * z_;
    apply_pinv(Jz, tmp_n_);
    qdot_ += z_ - tmp_n_;
  }
}

bool VelocityController::update(const Eigen::Ref<const Eigen::VectorXd>& q, double now) noexcept {
  return update(q, now, now);
}

bool VelocityController::update(const Eigen::Ref<const Eigen::VectorXd>& q, double now, double state_stamp) noexcept {
  if (!configured_) {
    Fault expected = Fault::None;
    fault_.compare_exchange_strong(expected, Fault::NotConfigured, std::memory_order_acq_rel);
    return false;
  }
  if (fault() != Fault::None) {
    command_.setZero();
    return false;
  }
  if (q.size() != n_) return fail(Fault::StateSize);
  if (!std::isfinite(now) || !std::isfinite(state_stamp)) return fail(Fault::TimeInvalid);
  if (!q.allFinite()) return fail(Fault::StateNotFinite);
  if (now - state_stamp > params_.state_timeout) return fail(Fault::StateStale);
  const StampedPose& target = target_buffer_.read();
  if (now - target.stamp > params_.target_timeout) return fail(Fault::TargetStale);
  target_ = target.pose;

  try {
    kin_->fk_and_jacobian(q, pose_, J_);
  } catch (...) {  // sizes were checked: not expected, but update must not throw
    return fail(Fault::KinematicsFailed);
  }
  if (!pose_.allFinite() || !J_.allFinite()) return fail(Fault::KinematicsFailed);
  if (!field_->twist(pose_, target_, twist_) || !twist_.allFinite()) return fail(Fault::FieldFailed);

  // Task-speed limit, one factor for the whole twist so its direction is kept.
  const double v = twist_.head<3>().norm(), w = twist_.tail<3>().norm();
  double s = 1.0;
  if (v > params_.max_linear_speed) s = params_.max_linear_speed / v;
  if (w * s > params_.max_angular_speed) s = params_.max_angular_speed / w;
  twist_ *= s;

  locked_.setConstant(false);
  locked_count_ = 0;
  decompose();
  sigma_min_ = std::sqrt(std::max(eig_.eigenvalues()(0), 0.0));
  solve(q);

  // 1. Lock joints that would reach or pass a position limit within this period (moving at most at their speed
  //    limit, as step 2 guarantees), and re-solve for the others (each pass locks >= 1 more joint). Locking
  //    before the limit, not only at it: a joint hovering just inside (a real or simulated arm's limit is soft)
  //    would otherwise make step 3 scale the whole command to ~0 and freeze the arm (measured with MuJoCo in the
  //    loop, docs/results.md). So a locked joint stops within one period's travel at its speed limit of its limit,
  //    and step 3 only binds for a joint already past it.
  const double h = params_.period;
  for (int pass = 0; pass < n_; ++pass) {
    bool changed = false;
    for (int i = 0; i < n_; ++i) {
      if (locked_(i)) continue;
      const double next = q(i) + std::copysign(std::min(std::abs(qdot_(i)), vel_limit_(i)), qdot_(i)) * h;
      if ((next >= hi_(i) && qdot_(i) > 0.0) || (next <= lo_(i) && qdot_(i) < 0.0)) {
        locked_(i) = true;
        J_.col(i).setZero();
        ++locked_count_;
        changed = true;
      }
    }
    if (!changed) break;
    decompose();
    solve(q);
  }
  for (int i = 0; i < n_; ++i)
    if (locked_(i)) qdot_(i) = 0.0;  // exact already (zero column, zero null entry); keeps it exact

  // 2. Joint speed limits: one factor for the whole command.
  double sv = 1.0;
  for (int i = 0; i < n_; ++i) {
    const double a = std::abs(qdot_(i));
    if (a * sv > vel_limit_(i)) sv = vel_limit_(i) / a;
  }
  // 3. Position limits one period ahead: one factor, so no joint crosses its (limit - margin).
  double sp = 1.0;
  for (int i = 0; i < n_; ++i) {
    const double step = sv * qdot_(i) * h;
    if (step > 0.0 && q(i) + step * sp > hi_(i)) sp = std::max(0.0, hi_(i) - q(i)) / step;
    if (step < 0.0 && q(i) + step * sp < lo_(i)) sp = std::max(0.0, q(i) - lo_(i)) / -step;
  }
  limit_scale_ = sv * sp;
  qdot_ *= limit_scale_;
  if (!qdot_.allFinite()) return fail(Fault::CommandNotFinite);
  command_ = qdot_;
  return true;
}

}  // namespace liesvf
