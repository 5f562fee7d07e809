#include "liesvf/control/sim.hpp"

#include <chrono>
#include <cmath>
#include <string>

#include "liesvf/errors.hpp"
#include "liesvf/field/analytic_field.hpp"  // detail::so3_log, rotation_angle

namespace liesvf {
namespace {

void check_size(const Eigen::Ref<const Eigen::VectorXd>& v, Eigen::Index n, const char* what) {
  if (v.size() != n)
    throw ShapeError(std::string(what) + " has " + std::to_string(v.size()) + " entries, expected " + std::to_string(n));
}
void check_finite(const Eigen::Ref<const Eigen::VectorXd>& v, const char* what) {
  if (!v.allFinite()) throw DomainError(std::string(what) + " is not finite");
}

}  // namespace

Sim::Sim(const Robot& robot, const Eigen::VectorXd& q0, const SimParams& params)
    : robot_(robot), params_(params), limits_(robot.limits()), rng_(params.seed) {
  check_size(q0, robot.dof(), "Sim: q0");
  check_finite(q0, "Sim: q0");
  auto nonneg = [](double x) { return std::isfinite(x) && x >= 0.0; };
  if (!nonneg(params.actuator_time_constant) || !nonneg(params.velocity_noise_std) ||
      !nonneg(params.position_noise_std))
    throw DomainError("SimParams: time constant and noise levels must be finite and >= 0");
  q_ = q0;
  qdot_.setZero(q0.size());
  measured_.resize(q0.size());
  executed_.resize(q0.size());
  clamp();
  measure();
}

void Sim::clamp() {
  if (!params_.clamp_to_limits) return;
  for (Eigen::Index i = 0; i < q_.size(); ++i) {
    if (q_(i) > limits_.upper(i)) {
      q_(i) = limits_.upper(i);
      qdot_(i) = 0.0;
    } else if (q_(i) < limits_.lower(i)) {
      q_(i) = limits_.lower(i);
      qdot_(i) = 0.0;
    }
  }
}

void Sim::measure() {
  measured_ = q_;
  if (params_.position_noise_std > 0.0)
    for (Eigen::Index i = 0; i < q_.size(); ++i) measured_(i) += params_.position_noise_std * normal_(rng_);
}

void Sim::step(const Eigen::Ref<const Eigen::VectorXd>& command, double dt) {
  check_size(command, q_.size(), "Sim::step: command");
  check_finite(command, "Sim::step: command");
  if (!(std::isfinite(dt) && dt > 0.0)) throw DomainError("Sim::step: dt must be finite and > 0");
  const double tau = params_.actuator_time_constant;
  if (tau > 0.0) {
    qdot_ += (1.0 - std::exp(-dt / tau)) * (command - qdot_);
  } else {
    qdot_ = command;
  }
  executed_ = qdot_;
  if (params_.velocity_noise_std > 0.0)
    for (Eigen::Index i = 0; i < q_.size(); ++i) executed_(i) += params_.velocity_noise_std * normal_(rng_);
  q_ += executed_ * dt;
  t_ += dt;
  clamp();
  measure();
}

void Sim::push(const Eigen::Ref<const Eigen::VectorXd>& dq) {
  check_size(dq, q_.size(), "Sim::push: dq");
  check_finite(dq, "Sim::push: dq");
  q_ += dq;
  clamp();
  measure();
}

void Sim::set_q(const Eigen::Ref<const Eigen::VectorXd>& q) {
  check_size(q, q_.size(), "Sim::set_q: q");
  check_finite(q, "Sim::set_q: q");
  q_ = q;
  clamp();
  measure();
}

Trajectory simulate(VelocityController& controller, Sim& sim, const SimulateOptions& options) {
  if (!controller.configured()) throw ModelError("simulate: the controller is not configured");
  const int n = sim.dof();
  if (controller.dof() != n)
    throw ShapeError("simulate: controller has " + std::to_string(controller.dof()) + " joints, sim " +
                     std::to_string(n));
  if (!(std::isfinite(options.rate) && options.rate > 0.0)) throw DomainError("simulate: rate must be > 0");
  if (!(std::isfinite(options.seconds) && options.seconds >= 0.0)) throw DomainError("simulate: seconds must be >= 0");
  if (!std::isfinite(options.t0)) throw DomainError("simulate: t0 must be finite");
  for (const auto& p : options.pushes) {
    check_size(p.second, n, "simulate: push");
    check_finite(p.second, "simulate: push");
  }
  for (const auto& c : options.target_changes) detail::check_rigid(c.second, "simulate: target change");

  const double dt = 1.0 / options.rate;
  const long steps = std::lround(options.seconds * options.rate);
  if (steps > 50000000L) throw DomainError("simulate: too many steps (seconds * rate > 5e7)");
  const Eigen::Index rows = steps + 1;
  Trajectory tr;
  tr.t.resize(rows);
  tr.q.resize(rows, n);
  tr.pose.resize(rows, 6);
  tr.command.resize(rows, n);
  tr.position_error.resize(rows);
  tr.rotation_error.resize(rows);
  tr.cycle_time.resize(rows);
  tr.fault.resize(static_cast<std::size_t>(rows));
  tr.target.resize(static_cast<std::size_t>(rows));

  Kinematics kin(sim.robot());
  std::vector<bool> push_done(options.pushes.size(), false), target_done(options.target_changes.size(), false);
  Eigen::Matrix4d pose;
  Eigen::Index used = rows;
  for (Eigen::Index k = 0; k < rows; ++k) {
    const double t = options.t0 + static_cast<double>(k) * dt;
    // Events are due at the first row at or after their time (half a step of slack against rounding).
    for (std::size_t e = 0; e < options.pushes.size(); ++e)
      if (!push_done[e] && t >= options.pushes[e].first - 0.5 * dt) {
        sim.push(options.pushes[e].second);
        push_done[e] = true;
      }
    for (std::size_t e = 0; e < options.target_changes.size(); ++e)
      if (!target_done[e] && t >= options.target_changes[e].first - 0.5 * dt) {
        controller.set_target(options.target_changes[e].second, t);
        target_done[e] = true;
      }
    if (options.on_step) options.on_step(static_cast<int>(k), t);

    const auto c0 = std::chrono::steady_clock::now();
    const bool ok = controller.update(sim.measured(), t);
    const auto c1 = std::chrono::steady_clock::now();

    kin.fk(sim.q(), pose);
    const Eigen::Matrix4d& H = controller.target();
    tr.t(k) = t;
    tr.q.row(k) = sim.q().transpose();
    tr.pose.row(k).head<3>() = pose.topRightCorner<3, 1>().transpose();
    tr.pose.row(k).tail<3>() = detail::so3_log(pose.topLeftCorner<3, 3>()).transpose();
    tr.command.row(k) = controller.command().transpose();
    tr.position_error(k) = (pose.topRightCorner<3, 1>() - H.topRightCorner<3, 1>()).norm();
    tr.rotation_error(k) = detail::rotation_angle(H.topLeftCorner<3, 3>().transpose() * pose.topLeftCorner<3, 3>());
    tr.cycle_time(k) = std::chrono::duration<double>(c1 - c0).count();
    tr.fault[static_cast<std::size_t>(k)] = controller.fault();
    tr.target[static_cast<std::size_t>(k)] = H;
    if (!ok && options.stop_on_fault) {
      used = k + 1;
      break;
    }
    if (k + 1 < rows) sim.step(controller.command(), dt);
  }
  if (used < rows) {
    tr.t.conservativeResize(used);
    tr.q.conservativeResize(used, n);
    tr.pose.conservativeResize(used, 6);
    tr.command.conservativeResize(used, n);
    tr.position_error.conservativeResize(used);
    tr.rotation_error.conservativeResize(used);
    tr.cycle_time.conservativeResize(used);
    tr.fault.resize(static_cast<std::size_t>(used));
    tr.target.resize(static_cast<std::size_t>(used));
  }
  return tr;
}

}  // namespace liesvf
