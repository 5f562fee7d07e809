#pragma once
// The real-time task-space velocity controller (ros2_control style: configure off-line, update in the loop).
//
// update(q, now):  FK -> pose -> field twist [p_dot; omega_world] (docs/conventions.md) -> task-speed limit ->
//   damped least-squares inverse of the base-frame Jacobian [v; w] -> optional null-space pull toward a home
//   posture -> joint limits, applied last -> joint velocities.
//
// Damped least squares. With J J^T = U diag(sigma_i^2) U^T (a fixed 6x6 eigenproblem),
//   J^+ = J^T U diag(1 / (sigma_i^2 + lambda_i^2)) U^T,  lambda_i^2 = lambda_max^2 (1 - (sigma_i / eps)^2) if
//   sigma_i < eps, else 0.
// That is Nakamura's / Maciejewski's singularity-robust inverse with the damping applied per singular direction:
// away from singularities (all sigma_i >= eps) it is the exact pseudo-inverse; a direction whose sigma_i drops
// below eps is damped progressively up to lambda_max (so its gain sigma/(sigma^2+lambda^2) stays <= 1/(2
// lambda_max)). It is a smooth matrix function of J J^T (continuous at sigma = eps), and structurally missing
// directions (a planar arm's z, roll, pitch: sigma = 0) contribute nothing instead of damping the whole task.
//
// Null space: qdot += z - J^+ J z (N = I - J^+ J, exact when undamped), z = k_null (q_home - q) + k_lim r(q), where
//   r_i(q) = max(0, lo_i + b_i - q_i) - max(0, q_i - (hi_i - b_i)),  b_i = zone (hi_i - lo_i)
// pushes a joint back out of the band of width b_i inside each of its limits (lo/hi: the limits minus the margin;
// joints without finite limits: r_i = 0). The task-space controller alone can steer a redundant arm into its
// limits, where the locking of step 1 below leaves it too few joints to finish the task (the planar arm of the
// SE(2) peg experiment, docs/results.md); the repulsion uses the redundancy to keep joints clear of them (on that
// arm it did not remove the folds, which the tool's path causes: measured there). Both terms are continuous and
// Lipschitz in q.
//
// Limits, in this order, after the inverse:
//  1. a joint whose command (at most its speed limit) would take it to or past a position limit (minus the
//     margin) within one period is locked: its Jacobian column and null-space entry are zeroed and the inverse is
//     solved again for the other joints (locked before the limit, within one period's travel of it, so a joint
//     hovering just inside a soft limit cannot freeze the arm in 3.);
//  2. joint velocity limits: the whole command is scaled (direction kept) so that |qdot_i| <= scale * limit_i;
//  3. position limits: the whole command is scaled so that no joint crosses (limit - margin) within one period.
//
// Faults (latched until clear_fault()): a non-finite or wrongly sized q, a non-finite time, a stale state stamp or
// target, a failed field, a non-finite pose or command. While faulted update returns false and a zero command.
//
// Threads: update() and the diagnostics belong to the control thread; set_target() may be called from any other
// thread while it runs (lock-free hand-over, RealtimeBuffer); fault() / clear_fault() are atomic. update()
// allocates nothing and never throws (tested with a malloc hook).
#include <Eigen/Core>
#include <Eigen/Eigenvalues>
#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>

#include "liesvf/control/rate_loop.hpp"  // monotonic_seconds()
#include "liesvf/control/realtime_buffer.hpp"
#include "liesvf/control/robot.hpp"
#include "liesvf/field/task_field.hpp"

namespace liesvf {

/// The largest chain the controller handles (its workspace has fixed maximal sizes, so update never allocates).
constexpr int kMaxDof = 16;

enum class Fault : std::uint8_t {
  None = 0,
  NotConfigured,   ///< update before configure
  StateSize,       ///< q.size() != dof
  StateNotFinite,  ///< q contains NaN / inf
  StateStale,      ///< now - state stamp > state_timeout
  TargetStale,     ///< now - target stamp > target_timeout (a target never set counts as stale)
  TimeInvalid,     ///< now or a stamp not finite
  FieldFailed,     ///< the field returned false or a non-finite twist
  KinematicsFailed,  ///< FK gave a non-finite pose / Jacobian
  CommandNotFinite ///< the solve produced a non-finite command (defensive; not expected)
};
/// "none", "not_configured", "state_size", ... (stable names, used by the CSV log and Python).
const char* to_string(Fault fault) noexcept;

struct ControllerParams {
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  /// lambda_max: the damping reached at a singularity (units of J's singular values: m/rad for position rows).
  double damping = 0.05;
  /// eps: damping starts when a singular value of J drops below this.
  double singular_threshold = 0.05;
  /// Null-space gain [1/s]; 0 disables the null-space term.
  double nullspace_gain = 0.0;
  /// Null-space joint-limit repulsion gain [1/s] (k_lim above); 0 disables it.
  double limit_avoidance_gain = 0.0;
  /// Width of the repelling band inside each limit, as a fraction of the joint's range, in (0, 0.5].
  double limit_avoidance_zone = 0.1;
  /// Home posture for the null-space term; empty: the mid-point of each joint's limits (0 if unlimited).
  Eigen::VectorXd home;
  /// Joint speed limits [rad/s or m/s] before scaling; empty: the URDF limits. Entries may be +inf.
  Eigen::VectorXd velocity_limits;
  /// The commanded |qdot_i| is kept <= velocity_scale * limit_i. In (0, 1] for the URDF limits.
  double velocity_scale = 1.0;
  /// Kept from each finite position limit [rad or m], >= 0.
  double position_margin = 0.0;
  /// The control period [s] used to look one step ahead at the position limits. > 0.
  double period = 0.002;
  /// Maximal age [s] of the state stamp / the target stamp at update; +inf disables the check.
  double state_timeout = kInf;
  double target_timeout = kInf;
  /// The task twist is scaled (direction kept) so that |p_dot| <= max_linear_speed and |omega| <= max_angular_speed.
  double max_linear_speed = kInf;
  double max_angular_speed = kInf;
};

class VelocityController {
 public:
  using Jacobian = Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::ColMajor, 6, kMaxDof>;
  using JointVector = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxDof, 1>;

  VelocityController();
  /// configure(robot, field, params).
  VelocityController(const Robot& robot, std::shared_ptr<TaskSpaceField> field, const ControllerParams& params = {});
  ~VelocityController();
  VelocityController(const VelocityController&) = delete;
  VelocityController& operator=(const VelocityController&) = delete;

  /// Not real-time. Validates params (ShapeError for a wrong vector size, DomainError for a bad value, ModelError
  /// for a chain with more than kMaxDof joints or a null field), preallocates the workspace, sets the target to
  /// field->default_target() (stamped "never": stale if target_timeout is finite), clears faults.
  void configure(const Robot& robot, std::shared_ptr<TaskSpaceField> field, const ControllerParams& params = {});
  /// Non-owning: `field` must outlive the controller.
  void configure(const Robot& robot, TaskSpaceField* field, const ControllerParams& params = {});
  bool configured() const { return configured_; }
  int dof() const { return n_; }
  const ControllerParams& params() const { return params_; }
  /// The effective joint speed limits (velocity_scale applied) and the position limits.
  const Eigen::VectorXd& velocity_limits() const { return vel_limit_; }
  const JointLimits& joint_limits() const { return limits_; }

  /// Any thread. Throws DomainError unless H is a rigid transform and stamp finite. stamp is on the clock of the
  /// `now` passed to update; the no-stamp overload stamps with monotonic_seconds() (RateLoop's clock).
  void set_target(const Eigen::Matrix4d& H, double stamp);
  void set_target(const Eigen::Matrix4d& H);

  /// Real-time. q measured at `now` [s]. Returns true and a finite command, or false, a zero command and a fault.
  bool update(const Eigen::Ref<const Eigen::VectorXd>& q, double now) noexcept;
  /// As above with the time the state was measured (checked against state_timeout).
  bool update(const Eigen::Ref<const Eigen::VectorXd>& q, double now, double state_stamp) noexcept;
  /// The joint velocities of the last update (size dof, zero before the first).
  const Eigen::VectorXd& command() const { return command_; }

  /// Any thread. The first fault since the last clear (latched), Fault::None when healthy.
  Fault fault() const noexcept { return fault_.load(std::memory_order_acquire); }
  void clear_fault() noexcept { fault_.store(Fault::None, std::memory_order_release); }

  // Diagnostics of the last successful update (control thread).
  const Eigen::Matrix4d& pose() const { return pose_; }         ///< tool pose from FK of q
  const Eigen::Matrix4d& target() const { return target_; }     ///< the target it used
  const Vector6d& task_twist() const { return twist_; }         ///< field twist after the speed limit
  double min_singular_value() const { return sigma_min_; }      ///< of the full Jacobian
  double damping() const { return lambda_; }                    ///< lambda on the smallest singular direction
  double limit_scale() const { return limit_scale_; }           ///< product of the velocity / position scalings
  int locked_joints() const { return locked_count_; }           ///< joints locked at a position limit

 private:
  struct StampedPose {
    Eigen::Matrix4d pose = Eigen::Matrix4d::Identity();
    double stamp = -std::numeric_limits<double>::infinity();
  };
  bool fail(Fault reason) noexcept;
  // y = J^+ x for the current J_ (after decompose()).
  void apply_pinv(const Vector6d& x, JointVector& out) noexcept;
  void decompose() noexcept;
  void solve(const Eigen::Ref<const Eigen::VectorXd>& q) noexcept;

  bool configured_ = false;
  int n_ = 0;
  ControllerParams params_;
  JointLimits limits_;
  Eigen::VectorXd vel_limit_, home_, lo_, hi_;  // lo_/hi_: position limits with the margin
  Eigen::VectorXd band_lo_, band_hi_;            // the limit repulsion's band edges (lo + b, hi - b; +-inf: none)
  std::shared_ptr<TaskSpaceField> field_;
  std::unique_ptr<Kinematics> kin_;
  RealtimeBuffer<StampedPose> target_buffer_;
  std::atomic<Fault> fault_{Fault::None};

  // Workspace (fixed maximal sizes: no heap).
  Jacobian J_;
  Eigen::Matrix<double, 6, 6> A_;
  Eigen::SelfAdjointEigenSolver<Eigen::Matrix<double, 6, 6>> eig_;
  Vector6d filter_;  // 1 / (sigma_i^2 + lambda_i^2) in eig_'s order
  JointVector qdot_, z_, tmp_n_;
  Vector6d tmp6_;
  Eigen::Matrix<bool, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxDof, 1> locked_;

  Eigen::VectorXd command_;
  Eigen::Matrix4d pose_ = Eigen::Matrix4d::Identity(), target_ = Eigen::Matrix4d::Identity();
  Vector6d twist_ = Vector6d::Zero();
  double sigma_min_ = 0.0, lambda_ = 0.0, limit_scale_ = 1.0;
  int locked_count_ = 0;
};

}  // namespace liesvf
