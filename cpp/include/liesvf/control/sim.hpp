#pragma once
// A kinematic joint-space simulator for the controller, and simulate(): N steps of controller + simulator without
// sleeping (tests, Python, offline runs).
//
// Sim: q += qdot_actual dt, with an optional first-order actuator lag (qdot_actual -> command with time constant
// tau, discretised exactly: qdot_actual += (1 - exp(-dt / tau)) (command - qdot_actual)), optional Gaussian
// velocity (process) noise and position (measurement) noise from a seeded generator, and optional clamping of q
// to the URDF position limits (a clamped joint stops). measured() = q + measurement noise, drawn per step.
#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <random>
#include <utility>
#include <vector>

#include "liesvf/control/controller.hpp"
#include "liesvf/control/robot.hpp"

namespace liesvf {

struct SimParams {
  double actuator_time_constant = 0.0;  ///< tau [s]; 0: the command is executed exactly
  double velocity_noise_std = 0.0;      ///< added to the executed joint velocity [rad/s]
  double position_noise_std = 0.0;      ///< added to the measured q [rad]
  std::uint64_t seed = 0;
  bool clamp_to_limits = true;
};

class Sim {
 public:
  /// Throws ShapeError if q0.size() != robot.dof(), DomainError for a non-finite q0 or a bad parameter.
  Sim(const Robot& robot, const Eigen::VectorXd& q0, const SimParams& params = {});

  /// Advances by dt > 0 under the joint-velocity command (ShapeError / DomainError on bad input). No allocation.
  void step(const Eigen::Ref<const Eigen::VectorXd>& command, double dt);
  /// Adds dq to the true q (a push), then clamps if enabled.
  void push(const Eigen::Ref<const Eigen::VectorXd>& dq);
  void set_q(const Eigen::Ref<const Eigen::VectorXd>& q);

  const Eigen::VectorXd& q() const { return q_; }               ///< true joint positions
  const Eigen::VectorXd& velocity() const { return qdot_; }     ///< executed joint velocities
  const Eigen::VectorXd& measured() const { return measured_; } ///< q + measurement noise
  double time() const { return t_; }
  int dof() const { return static_cast<int>(q_.size()); }
  const SimParams& params() const { return params_; }
  const Robot& robot() const { return robot_; }

 private:
  void clamp();
  void measure();
  Robot robot_;
  SimParams params_;
  JointLimits limits_;
  Eigen::VectorXd q_, qdot_, measured_, executed_;
  double t_ = 0.0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> normal_{0.0, 1.0};
};

struct SimulateOptions {
  double rate = 500.0;    ///< controller rate [Hz]; dt = 1 / rate
  double seconds = 5.0;   ///< rows t = 0, dt, ..., steps dt with steps = round(seconds * rate)
  double t0 = 0.0;        ///< time of the first row; the controller's `now` is t0 + k dt
  /// (time, dq): sim.push(dq) before the first row with t >= time.
  std::vector<std::pair<double, Eigen::VectorXd>> pushes;
  /// (time, H): controller.set_target(H, t) before the first row with t >= time.
  std::vector<std::pair<double, Eigen::Matrix4d>> target_changes;
  /// Called before each update with (row, t) (e.g. to count progress or inject events); may be empty.
  std::function<void(int, double)> on_step;
  bool stop_on_fault = false;  ///< end (rows truncated) at the first faulted update
};

/// One row per control step, evaluated on the TRUE q (not the noisy measurement) before the command is applied.
struct Trajectory {
  Eigen::VectorXd t;                               ///< [rows]
  Eigen::MatrixXd q;                               ///< [rows, dof]
  Eigen::MatrixXd pose;                            ///< [rows, 6]: xyz, rotation vector Log(R)
  Eigen::MatrixXd command;                         ///< [rows, dof]: the controller's output
  Eigen::VectorXd position_error;                  ///< |p - p_H| [m] w.r.t. the target of that step
  Eigen::VectorXd rotation_error;                  ///< angle of R_H^T R [rad]
  Eigen::VectorXd cycle_time;                      ///< wall time of update() [s]
  std::vector<Fault> fault;                        ///< controller fault after the update
  std::vector<Eigen::Matrix4d> target;             ///< the target used
  int rows() const { return static_cast<int>(t.size()); }
};

/// Runs the loop: per row, apply due events, update(sim.measured(), t), record, sim.step(command, dt) (not after
/// the last row). The controller must be configured for sim's robot (ShapeError otherwise); its params.period is
/// not changed (set it to 1 / rate). No sleeping.
Trajectory simulate(VelocityController& controller, Sim& sim, const SimulateOptions& options);

}  // namespace liesvf
