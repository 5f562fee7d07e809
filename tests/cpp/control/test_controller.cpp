// Over 500 lines: the controller's properties share one independent reference (the damped least squares per
// singular value of the full Jacobian) and the robots built from urdf/; one suite per concern, in this order.
// VelocityController, Sim/simulate, RealtimeBuffer and LogLinearField.
// References are independent of the controller's own solve: Eigen's JacobiSVD on the full 6 x n Jacobian
// (minimum-norm least squares, and the damped inverse written per singular value), Eigen::AngleAxis for SO(3).
// Over 500 lines: the controller suites share the reference solve, the rigs and the test fields below.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <random>
#include <thread>
#include <vector>

#include "liesvf/control/controller.hpp"
#include "liesvf/control/realtime_buffer.hpp"
#include "liesvf/control/robot.hpp"
#include "liesvf/control/sim.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/analytic_field.hpp"

#include "alloc_counter.hpp"
#include "reference_linalg.hpp"

using liesvf_test::g_allocations;
using liesvf_test::g_counting;

namespace {

using liesvf::ControllerParams;
using liesvf::Fault;
using liesvf::LogLinearField;
using liesvf::Robot;
using liesvf::VelocityController;
using Vec = Eigen::VectorXd;
using Mat4 = Eigen::Matrix4d;
using Jac = Eigen::Matrix<double, 6, Eigen::Dynamic>;

const std::string kUrdf = std::string(LIESVF_SOURCE_DIR) + "/urdf/";
constexpr double kInf = std::numeric_limits<double>::infinity();

Robot kuka() { return Robot::from_urdf_file(kUrdf + "kuka_lwr4.urdf", "world", "R_endeffector_link"); }
Robot planar() { return Robot::from_urdf_file(kUrdf + "planar5_robot.urdf", "world", "link_ee"); }

Vec kuka_goal() { return (Vec(7) << 0.3, 0.6, -0.2, -1.2, 0.4, 0.7, 0.1).finished(); }
Vec planar_goal() { return (Vec(5) << 0.4, 0.5, -0.6, 0.7, 0.3).finished(); }

Eigen::Matrix3d exp_so3(const Eigen::Vector3d& w) {
  const double t = w.norm();
  return t == 0.0 ? Eigen::Matrix3d::Identity() : Eigen::AngleAxisd(t, w / t).toRotationMatrix();
}

double pos_err(const Mat4& A, const Mat4& B) { return (A.topRightCorner<3, 1>() - B.topRightCorner<3, 1>()).norm(); }
double rot_err(const Mat4& A, const Mat4& B) {
  return Eigen::AngleAxisd(B.topLeftCorner<3, 3>().transpose() * A.topLeftCorner<3, 3>()).angle();
}

// Reference damped inverse from the SVD of J (not the controller's eigen-decomposition of J J^T).
Vec reference_dls(const Jac& J, const liesvf::Vector6d& x, double lmax, double eps) {
  const liesvf_test::FullSvd svd = liesvf_test::full_svd(J);
  const Eigen::VectorXd& s = svd.s;
  Eigen::VectorXd y = svd.U.transpose() * x;
  Eigen::VectorXd out = Eigen::VectorXd::Zero(J.cols());
  for (Eigen::Index i = 0; i < s.size(); ++i) {
    const double l2 = s(i) < eps ? lmax * lmax * (1 - (s(i) / eps) * (s(i) / eps)) : 0.0;
    const double d = s(i) * s(i) + l2;
    if (d > 0) out += svd.V.col(i) * (s(i) / d * y(i));
  }
  return out;
}

// A field that fails on demand (returns false, or a NaN twist while claiming success).
class FlakyField : public liesvf::TaskSpaceField {
 public:
  enum Mode { Ok, ReturnFalse, ReturnNaN } mode = Ok;
  LogLinearField inner{1.0, 1.0};
  bool twist(const Mat4& pose, const Mat4& target, liesvf::Vector6d& out) noexcept override {
    if (mode == ReturnFalse) return false;
    const bool ok = inner.twist(pose, target, out);
    if (mode == ReturnNaN) out(2) = std::nan("");
    return ok;
  }
  Mat4 default_target() const override { return Mat4::Identity(); }
};

// ---- the analytic field -------------------------------------------------------------------------------------

TEST(LogLinearField, So3LogInvertsAngleAxis) {
  std::mt19937_64 rng(1);
  std::uniform_real_distribution<double> u(-1, 1);
  std::vector<double> angles = {0.0, 1e-12, 1e-7, 1e-4, 0.3, 1.0, 2.5, M_PI - 1e-2, M_PI - 1e-5, M_PI - 1e-9};
  for (double theta : angles)
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::Vector3d n = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
      const Eigen::Matrix3d R = Eigen::AngleAxisd(theta, n).toRotationMatrix();
      const Eigen::Vector3d w = liesvf::detail::so3_log(R);
      EXPECT_LT((w - theta * n).norm(), 1e-7 + 1e-9 / std::max(M_PI - theta, 1e-9)) << theta;
      EXPECT_NEAR(liesvf::detail::rotation_angle(R), theta, 1e-9);
    }
  // Exactly pi: the axis with a positive largest component (docs/conventions.md).
  const Eigen::Vector3d w = liesvf::detail::so3_log(Eigen::Vector3d(-1, 1, -1).asDiagonal().toDenseMatrix());
  EXPECT_LT((w - Eigen::Vector3d(0, M_PI, 0)).norm(), 1e-12);
  const Eigen::Matrix3d Rxy = (Eigen::Matrix3d() << 0, 1, 0, 1, 0, 0, 0, 0, -1).finished();  // pi about (1,1,0)/sqrt2
  EXPECT_LT((liesvf::detail::so3_log(Rxy) - M_PI * Eigen::Vector3d(1, 1, 0).normalized()).norm(), 1e-12);
}

TEST(LogLinearField, ErrorsDecayExponentially) {
  // One small Euler step of the closed loop shrinks the chart error by (1 - k dt) along its own direction.
  std::mt19937_64 rng(2);
  std::uniform_real_distribution<double> u(-1, 1);
  const double kp = 1.7, kr = 0.8, dt = 1e-6;
  for (int trial = 0; trial < 50; ++trial) {
    Mat4 H = Mat4::Identity(), X = Mat4::Identity();
    H.topLeftCorner<3, 3>() = exp_so3(Eigen::Vector3d(u(rng), u(rng), u(rng)));
    H.topRightCorner<3, 1>() = Eigen::Vector3d(u(rng), u(rng), u(rng));
    X.topLeftCorner<3, 3>() = exp_so3(2.0 * Eigen::Vector3d(u(rng), u(rng), u(rng)) / std::sqrt(3.0));
    X.topRightCorner<3, 1>() = Eigen::Vector3d(u(rng), u(rng), u(rng));
    LogLinearField f(kp, kr, H);
    liesvf::Vector6d xi;
    ASSERT_TRUE(f.twist(X, H, xi));
    const Eigen::Matrix3d R = X.topLeftCorner<3, 3>(), RH = H.topLeftCorner<3, 3>();
    const Eigen::Vector3d z0 = Eigen::AngleAxisd(RH.transpose() * R).angle() * Eigen::AngleAxisd(RH.transpose() * R).axis();
    const Eigen::Matrix3d R1 = exp_so3(xi.tail<3>() * dt) * R;  // omega is in the world frame
    const Eigen::AngleAxisd aa1(RH.transpose() * R1);
    const Eigen::Vector3d z1 = aa1.angle() * aa1.axis();
    EXPECT_LT((z1 - (1 - kr * dt) * z0).norm(), 1e-10);
    const Eigen::Vector3d p = X.topRightCorner<3, 1>(), pH = H.topRightCorner<3, 1>();
    EXPECT_LT((p + xi.head<3>() * dt - pH - (1 - kp * dt) * (p - pH)).norm(), 1e-14);
  }
}

TEST(LogLinearField, RejectsBadInput) {
  EXPECT_THROW(LogLinearField(-1, 1), liesvf::DomainError);
  EXPECT_THROW(LogLinearField(1, std::nan("")), liesvf::DomainError);
  Mat4 bad = Mat4::Identity();
  bad(0, 0) = 2;
  EXPECT_THROW(LogLinearField(1, 1, bad), liesvf::DomainError);
  LogLinearField f(1, 1);
  liesvf::Vector6d xi;
  Mat4 nanpose = Mat4::Identity();
  nanpose(0, 3) = std::nan("");
  EXPECT_FALSE(f.twist(nanpose, Mat4::Identity(), xi));
}

// ---- the inverse --------------------------------------------------------------------------------------------

struct Rig {
  Robot robot;
  std::shared_ptr<LogLinearField> field;
  VelocityController ctrl;
  Rig(Robot r, const Mat4& target, ControllerParams p, double k = 1.0)
      : robot(std::move(r)), field(std::make_shared<LogLinearField>(k, k, target)) {
    if (p.velocity_limits.size() == 0) p.velocity_limits = Vec::Constant(robot.dof(), kInf);
    ctrl.configure(robot, field, p);
  }
};

TEST(VelocityController, UndampedIsTheMinimumNormPseudoInverse) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  const Robot r = kuka();
  int checked = 0;
  for (int trial = 0; trial < 40; ++trial) {
    Vec q = kuka_goal();
    for (int i = 0; i < 7; ++i) q(i) += u(rng);
    Vec qt = q;
    for (int i = 0; i < 7; ++i) qt(i) += 0.3 * u(rng);
    const Jac J = r.jacobian(q);
    ControllerParams p;
    p.singular_threshold = 0.05;
    const double s_min = liesvf_test::singular_values(J).minCoeff();
    if (s_min < 0.06) continue;  // keep clear of the damped band
    Rig s(r, r.fk(qt), p);
    ASSERT_TRUE(s.ctrl.update(q, 0.0));
    liesvf::Vector6d xi;
    ASSERT_TRUE(s.field->twist(r.fk(q), r.fk(qt), xi));
    const Vec ref = liesvf_test::min_norm_solve(J, xi);
    EXPECT_LT((s.ctrl.command() - ref).norm(), 1e-9 * (1 + ref.norm()));
    EXPECT_LT((J * s.ctrl.command() - xi).norm(), 1e-9 * (1 + xi.norm()));
    EXPECT_EQ(s.ctrl.damping(), 0.0);
    EXPECT_NEAR(s.ctrl.min_singular_value(), s_min, 1e-9);
    ++checked;
  }
  EXPECT_GT(checked, 20);
}

TEST(VelocityController, DampingMatchesSvdReferenceAndBoundsGainAtSingularity) {
  const Robot r = kuka();
  ControllerParams p;
  p.damping = 0.08;
  p.singular_threshold = 0.1;
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-1, 1);
  // Around the stretched (singular) configuration q = 0 and on it.
  for (int trial = 0; trial < 30; ++trial) {
    Vec q = Vec::Zero(7);
    if (trial > 0)
      for (int i = 0; i < 7; ++i) q(i) = 0.05 * u(rng) * (trial % 3);
    Vec qt = Vec::Zero(7);
    for (int i = 0; i < 7; ++i) qt(i) = 0.4 * u(rng);
    Rig s(r, r.fk(qt), p);
    ASSERT_TRUE(s.ctrl.update(q, 0.0));
    liesvf::Vector6d xi;
    s.field->twist(r.fk(q), r.fk(qt), xi);
    const Vec ref = reference_dls(r.jacobian(q), xi, p.damping, p.singular_threshold);
    EXPECT_LT((s.ctrl.command() - ref).norm(), 1e-7 * (1 + ref.norm())) << trial;
    // Bounded gain: each singular direction's gain sigma / (sigma^2 + lambda(sigma)^2) is at most its maximum
    // over sigma in [0, eps] (beyond eps it is 1 / sigma < 1 / eps).
    double bound = 1.0 / p.singular_threshold;
    for (int k = 1; k <= 10000; ++k) {
      const double sg = p.singular_threshold * k / 10000.0, e = sg / p.singular_threshold;
      bound = std::max(bound, sg / (sg * sg + p.damping * p.damping * (1 - e * e)));
    }
    EXPECT_LE(s.ctrl.command().norm(), bound * xi.norm() * (1 + 1e-9));
    if (trial == 0) {
      EXPECT_LT(s.ctrl.min_singular_value(), 1e-6);
      EXPECT_NEAR(s.ctrl.damping(), p.damping, 1e-6);
    }
  }
}

double worst_command_jump_through_elbow_singularity(double damping) {
  // Walk the elbow (R_EB) through 0, the stretched-arm singularity; the largest change of the command between
  // neighbouring configurations (3e-4 rad apart).
  const Robot r = kuka();
  ControllerParams p;
  p.damping = damping;
  p.singular_threshold = 0.08;
  Rig s(r, r.fk(kuka_goal()), p);
  Vec q(7);
  q << 0.1, 0.3, 0.0, 0.3, 0.0, 0.2, 0.0;
  Vec prev;
  double worst = 0.0;
  for (int k = 0; k <= 2001; ++k) {
    q(3) = 0.3 - 0.6 * k / 2001.0;
    EXPECT_TRUE(s.ctrl.update(q, 0.0));
    if (k > 0) worst = std::max(worst, (s.ctrl.command() - prev).norm());
    prev = s.ctrl.command();
  }
  return worst;
}

TEST(VelocityController, CommandIsContinuousThroughTheDampedBand) {
  const double damped = worst_command_jump_through_elbow_singularity(0.05);
  const double undamped = worst_command_jump_through_elbow_singularity(0.0);
  std::printf("[singularity] worst command jump per step: damped %.3g, undamped %.3g rad/s\n", damped, undamped);
  EXPECT_LT(damped, 0.05);
  EXPECT_LT(damped, 0.1 * undamped);  // the walk does cross the singularity
}

TEST(VelocityController, PlanarArmStructuralRankDeficiencyDoesNotDampTheTask) {
  // The planar arm cannot move in z / roll / pitch (sigma = 0 there); its x, y, yaw task is solved exactly.
  const Robot r = planar();
  Vec q = planar_goal(), qt = planar_goal();
  q(1) += 0.3;
  q(3) -= 0.2;
  ControllerParams p;
  Rig s(r, r.fk(qt), p);
  ASSERT_TRUE(s.ctrl.update(q, 0.0));
  liesvf::Vector6d xi;
  s.field->twist(r.fk(q), r.fk(qt), xi);
  EXPECT_LT(std::abs(xi(2)) + std::abs(xi(3)) + std::abs(xi(4)), 1e-12);
  const Jac J = r.jacobian(q);
  EXPECT_LT((J * s.ctrl.command() - xi).norm(), 1e-9);
  EXPECT_LT(s.ctrl.min_singular_value(), 1e-9);
}

// With a task twist (target != FK(q)), the null-space terms of p change the command but not its task velocity:
// J qdot equals that of the controller with default params (no null-space terms).
void expect_null_space_only(const Robot& r, const Vec& q, const Mat4& target, const ControllerParams& p) {
  Rig with(r, target, p);
  Rig without(r, target, ControllerParams{});
  ASSERT_TRUE(with.ctrl.update(q, 0.0));
  ASSERT_TRUE(without.ctrl.update(q, 0.0));
  const Jac J = r.jacobian(q);
  EXPECT_LT((J * with.ctrl.command() - J * without.ctrl.command()).norm(), 1e-9);
  EXPECT_GT((with.ctrl.command() - without.ctrl.command()).norm(), 1e-3);
}

TEST(VelocityController, NullSpaceTermLeavesTheTaskAlone) {
  const Robot r = kuka();
  ControllerParams p;
  p.nullspace_gain = 2.0;
  p.home = Vec::Zero(7);
  Vec q = kuka_goal();
  // At the target the task twist is 0: the command is the projected pull toward home.
  Rig at(r, r.fk(q), p);
  ASSERT_TRUE(at.ctrl.update(q, 0.0));
  const Jac J = r.jacobian(q);
  EXPECT_LT((J * at.ctrl.command()).norm(), 1e-9);
  const Vec pull = p.nullspace_gain * (p.home - q);
  EXPECT_GT(at.ctrl.command().dot(pull), 0.0);  // N is a projector: z^T N z >= 0, > 0 for this redundant arm
  EXPECT_GT(at.ctrl.command().norm(), 1e-3);
  // Away from the target: same task velocity as without the null-space term.
  Vec qt = q;
  qt(1) += 0.2;
  qt(4) -= 0.3;
  expect_null_space_only(r, q, r.fk(qt), p);
}

TEST(VelocityController, LimitAvoidancePushesOutOfTheBandAndLeavesTheTaskAlone) {
  // At the target (zero task twist) the command is N r(q) k_lim: a joint inside the band near its upper limit is
  // driven back, the task velocity stays zero, and outside every band the term is exactly zero.
  const Robot r = kuka();
  const auto& L = r.limits();
  ControllerParams p;
  p.limit_avoidance_gain = 3.0;
  p.limit_avoidance_zone = 0.1;
  Vec q = kuka_goal();
  Rig clear(r, r.fk(q), p);
  ASSERT_TRUE(clear.ctrl.update(q, 0.0));
  EXPECT_LT(clear.ctrl.command().norm(), 1e-12);  // kuka_goal lies outside every band
  const int j = 2;  // the upper-arm roll takes part in the self-motion (the elbow, joint 3, does not)
  q(j) = L.upper(j) - 0.02 * (L.upper(j) - L.lower(j));   // 2 % of the range from the limit: in the 10 % band
  Rig near(r, r.fk(q), p);
  ASSERT_TRUE(near.ctrl.update(q, 0.0));
  const Jac J = r.jacobian(q);
  EXPECT_LT((J * near.ctrl.command()).norm(), 1e-9);
  Vec push = Vec::Zero(7);
  push(j) = p.limit_avoidance_gain * -(q(j) - (L.upper(j) - 0.1 * (L.upper(j) - L.lower(j))));
  EXPECT_GT(near.ctrl.command().dot(push), 0.0);       // z^T N z > 0 for this redundant arm
  EXPECT_LT(near.ctrl.command()(j), 0.0);              // joint j moves away from its upper limit
  // The same with a task twist: the task velocity equals that without the term.
  Vec qt = kuka_goal();
  qt(1) += 0.2;
  expect_null_space_only(r, q, r.fk(qt), p);
}

TEST(ClosedLoop, LimitAvoidanceKeepsThePlanarArmOutOfItsBands) {
  // From rest in a band at the target pose the null-space repulsion alone (zero task twist) walks the joint back
  // toward the band's edge (the gap decays like exp(-k_lim N_jj t)), and the tool stays put.
  const Robot r = planar();
  const auto& L = r.limits();
  Vec q = planar_goal();
  q(2) = L.lower(2) + 0.03 * (L.upper(2) - L.lower(2));
  ControllerParams p;
  p.limit_avoidance_gain = 2.0;
  p.period = 0.01;
  Rig s(r, r.fk(q), p);
  const Mat4 start = r.fk(q);
  for (int k = 0; k < 600; ++k) {
    ASSERT_TRUE(s.ctrl.update(q, 0.01 * k));
    q += 0.01 * s.ctrl.command();
  }
  const double edge = L.lower(2) + 0.1 * (L.upper(2) - L.lower(2));
  const double gap0 = edge - (L.lower(2) + 0.03 * (L.upper(2) - L.lower(2)));
  EXPECT_LT(edge - q(2), 0.2 * gap0);
  EXPECT_LT(pos_err(r.fk(q), start), 1e-3);
  EXPECT_LT(rot_err(r.fk(q), start), 1e-3);
}

TEST(VelocityController, TaskSpeedLimitKeepsDirection) {
  const Robot r = kuka();
  Vec q = kuka_goal(), qt = kuka_goal();
  qt(0) += 0.8;
  qt(5) -= 0.8;
  ControllerParams p;
  p.max_linear_speed = 0.05;
  p.max_angular_speed = 0.1;
  Rig s(r, r.fk(qt), p, 3.0);
  ASSERT_TRUE(s.ctrl.update(q, 0.0));
  liesvf::Vector6d xi;
  s.field->twist(r.fk(q), r.fk(qt), xi);
  const liesvf::Vector6d out = s.ctrl.task_twist();
  EXPECT_LE(out.head<3>().norm(), p.max_linear_speed * (1 + 1e-12));
  EXPECT_LE(out.tail<3>().norm(), p.max_angular_speed * (1 + 1e-12));
  EXPECT_GT(std::max(out.head<3>().norm() / p.max_linear_speed, out.tail<3>().norm() / p.max_angular_speed), 1 - 1e-9);
  EXPECT_LT((out.normalized() - xi.normalized()).norm(), 1e-12);
}

TEST(VelocityController, JointSpeedLimitScalesTheWholeCommand) {
  const Robot r = kuka();
  Vec q = kuka_goal(), qt = kuka_goal();
  for (int i = 0; i < 7; ++i) qt(i) += (i % 2 ? 0.4 : -0.4);
  ControllerParams p;
  Rig free(r, r.fk(qt), p, 5.0);
  ControllerParams lp;
  lp.velocity_scale = 0.1;  // of the URDF limits
  Rig lim(r, r.fk(qt), lp, 5.0);
  lim.ctrl.configure(r, lim.field, lp);  // URDF limits (Rig replaced them by inf)
  ASSERT_TRUE(free.ctrl.update(q, 0.0));
  ASSERT_TRUE(lim.ctrl.update(q, 0.0));
  const Vec a = free.ctrl.command(), b = lim.ctrl.command();
  const Vec vmax = 0.1 * r.limits().velocity;
  EXPECT_NEAR((b.cwiseAbs().array() / vmax.array()).maxCoeff(), 1.0, 1e-12);  // active, not exceeded
  EXPECT_LT((b.normalized() - a.normalized()).norm(), 1e-12);              // direction kept
  EXPECT_LT(lim.ctrl.limit_scale(), 1.0);
}

// Joint R_EB `offset` inside its lower limit (+ margin), the target beyond that limit for it: the joint is locked
// (no further out), the others carry on with real task progress, and the one-factor position scaling does not
// freeze the arm (a joint a hair inside used to scale the whole command to ~0).
void expect_locked_and_progressing(double margin, double offset) {
  const Robot r = kuka();
  const auto& L = r.limits();
  ControllerParams p;
  p.position_margin = margin;
  p.period = 0.004;
  Vec q = kuka_goal();
  q(3) = L.lower(3) + margin + offset;
  Vec qt = q;
  qt(3) -= 0.3;
  qt(1) += 0.2;
  Rig s(r, r.fk(qt), p);
  ASSERT_TRUE(s.ctrl.update(q, 0.0));
  EXPECT_EQ(s.ctrl.command()(3), 0.0);
  EXPECT_GE(s.ctrl.locked_joints(), 1);
  EXPECT_GT(s.ctrl.limit_scale(), 0.5);
  liesvf::Vector6d xi;
  s.field->twist(r.fk(q), r.fk(qt), xi);
  EXPECT_GT((r.jacobian(q) * s.ctrl.command()).dot(xi), 0.1 * xi.squaredNorm());
}

TEST(VelocityController, JointAtItsLimitDoesNotMoveFurtherOutAndTheOthersCarryOn) {
  expect_locked_and_progressing(0.01, 0.0);
}

TEST(VelocityController, AJointJustInsideItsLimitDoesNotFreezeTheArm) { expect_locked_and_progressing(0.0, 1e-6); }

TEST(VelocityController, NoJointCrossesItsLimitWithinOnePeriod) {
  const Robot r = kuka();
  const auto& L = r.limits();
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0, 1);
  ControllerParams p;
  p.period = 0.01;
  p.position_margin = 0.02;
  int touched = 0;
  for (int trial = 0; trial < 300; ++trial) {
    Vec q(7), qt(7);
    for (int i = 0; i < 7; ++i) {
      // Many joints near (or beyond) a limit.
      const double w = L.upper(i) - L.lower(i);
      q(i) = L.lower(i) + w * (u(rng) < 0.4 ? (u(rng) < 0.5 ? 0.01 * u(rng) - 0.005 : 1 - 0.01 * u(rng) + 0.005) : u(rng));
      qt(i) = L.lower(i) + w * u(rng);
    }
    Rig s(r, r.fk(qt), p, 4.0);
    s.ctrl.configure(r, s.field, p);  // URDF speed limits
    ASSERT_TRUE(s.ctrl.update(q, 0.0));
    const Vec next = q + s.ctrl.command() * p.period;
    for (int i = 0; i < 7; ++i) {
      const double lo = L.lower(i) + p.position_margin, hi = L.upper(i) - p.position_margin;
      if (q(i) <= hi) {
        EXPECT_LE(next(i), hi + 1e-12) << trial << " " << i;
      }
      if (q(i) >= lo) {
        EXPECT_GE(next(i), lo - 1e-12) << trial << " " << i;
      }
      if (q(i) > hi) {
        EXPECT_LE(s.ctrl.command()(i), 0.0);  // beyond: only back in
      }
      if (q(i) < lo) {
        EXPECT_GE(s.ctrl.command()(i), 0.0);
      }
      EXPECT_LE(std::abs(s.ctrl.command()(i)), L.velocity(i) * (1 + 1e-12));
    }
    touched += s.ctrl.locked_joints() > 0 || s.ctrl.limit_scale() < 1.0;
  }
  EXPECT_GT(touched, 50);  // the limits were actually exercised
}

// ---- closed loop ------------------------------------------------------------------------------------------

struct ConvergenceResult {
  int converged = 0, runs = 0, limit_violations = 0;
  double worst_pos = 0, worst_rot = 0;
};

ConvergenceResult converge_from_random_starts(const Robot& r, const Vec& goal, int runs, double seconds, unsigned seed) {
  const auto& L = r.limits();
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  const Mat4 H = r.fk(goal);
  auto field = std::make_shared<LogLinearField>(2.5, 2.5, H);
  ControllerParams p;
  p.period = 1.0 / 200.0;
  p.position_margin = 0.01;
  VelocityController ctrl(r, field, p);
  ConvergenceResult res;
  for (int run = 0; run < runs; ++run) {
    Vec q0 = goal;
    for (int i = 0; i < goal.size(); ++i) q0(i) += u(rng);
    liesvf::SimParams sp;
    sp.clamp_to_limits = false;  // a violation must show, not be hidden by the simulator
    liesvf::Sim sim(r, q0, sp);
    ctrl.configure(r, field, p);
    liesvf::SimulateOptions opt;
    opt.rate = 200.0;
    opt.seconds = seconds;
    const liesvf::Trajectory tr = liesvf::simulate(ctrl, sim, opt);
    const double pe = tr.position_error(tr.rows() - 1), re = tr.rotation_error(tr.rows() - 1);
    res.worst_pos = std::max(res.worst_pos, pe);
    res.worst_rot = std::max(res.worst_rot, re);
    res.converged += pe <= 1e-3 && re <= 1e-3;
    for (int k = 0; k < tr.rows(); ++k)
      for (int i = 0; i < goal.size(); ++i) res.limit_violations += tr.q(k, i) < L.lower(i) || tr.q(k, i) > L.upper(i);
    for (const auto f : tr.fault) EXPECT_EQ(f, Fault::None);
    ++res.runs;
  }
  return res;
}

TEST(ClosedLoop, KukaConvergesFromRandomStarts) {
  const auto res = converge_from_random_starts(kuka(), kuka_goal(), 100, 6.0, 11);
  std::printf("[kuka] converged %d/%d, worst final position error %.3g m, rotation error %.3g rad\n", res.converged,
              res.runs, res.worst_pos, res.worst_rot);
  EXPECT_GE(res.converged, 99);
  EXPECT_EQ(res.limit_violations, 0);
}

TEST(ClosedLoop, PlanarArmConvergesFromRandomStarts) {
  const auto res = converge_from_random_starts(planar(), planar_goal(), 100, 6.0, 12);
  std::printf("[planar5] converged %d/%d, worst final position error %.3g m, rotation error %.3g rad\n",
              res.converged, res.runs, res.worst_pos, res.worst_rot);
  EXPECT_GE(res.converged, 99);
  EXPECT_EQ(res.limit_violations, 0);
}


TEST(ClosedLoop, RecoversFromPushesWithLagAndNoise) {
  const Robot r = kuka();
  const Mat4 H = r.fk(kuka_goal());
  auto field = std::make_shared<LogLinearField>(2.5, 2.5, H);
  ControllerParams p;
  p.period = 1.0 / 200.0;
  VelocityController ctrl(r, field, p);
  liesvf::SimParams sp;
  sp.actuator_time_constant = 0.02;
  sp.position_noise_std = 1e-6;
  sp.seed = 7;
  liesvf::Sim sim(r, kuka_goal(), sp);
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<double> u(-0.3, 0.3);
  liesvf::SimulateOptions opt;
  opt.rate = 200.0;
  opt.seconds = 20.0;  // each push gets 6 s (1200 samples) to recover; the last one ends at 20 s
  for (double t : {2.0, 8.0, 14.0}) {
    Vec dq(7);
    for (int i = 0; i < 7; ++i) dq(i) = u(rng);
    opt.pushes.emplace_back(t, dq);
  }
  const auto tr = liesvf::simulate(ctrl, sim, opt);
  ASSERT_GE(tr.rows(), 400 + 1200 * 2 + 1200);
  for (int push = 0; push < 3; ++push) {
    const int k = 400 + 1200 * push;
    EXPECT_GT(tr.position_error(k) + tr.rotation_error(k), 0.02) << "push " << push << " had no effect";
    EXPECT_LT(tr.position_error(k + 1199), 1e-3) << push;
    EXPECT_LT(tr.rotation_error(k + 1199), 1e-3) << push;
  }
}

// ---- faults -----------------------------------------------------------------------------------------------

TEST(Faults, NonFiniteStateGivesZeroCommandAndLatches) {
  const Robot r = kuka();
  Vec qt = kuka_goal();
  qt(0) += 0.3;
  Rig s(r, r.fk(qt), ControllerParams{});
  Vec q = kuka_goal();
  ASSERT_TRUE(s.ctrl.update(q, 0.0));
  EXPECT_GT(s.ctrl.command().norm(), 0.0);
  for (double bad : {std::nan(""), kInf, -kInf}) {
    Vec qb = q;
    qb(2) = bad;
    EXPECT_FALSE(s.ctrl.update(qb, 0.01));
    EXPECT_EQ(s.ctrl.fault(), Fault::StateNotFinite);
    EXPECT_TRUE(s.ctrl.command().allFinite());
    EXPECT_EQ(s.ctrl.command().norm(), 0.0);
    EXPECT_FALSE(s.ctrl.update(q, 0.02));  // latched
    EXPECT_EQ(s.ctrl.command().norm(), 0.0);
    s.ctrl.clear_fault();
    EXPECT_TRUE(s.ctrl.update(q, 0.03));
    EXPECT_GT(s.ctrl.command().norm(), 0.0);
  }
  EXPECT_FALSE(s.ctrl.update(Vec::Zero(6), 0.0));
  EXPECT_EQ(s.ctrl.fault(), Fault::StateSize);
  s.ctrl.clear_fault();
  EXPECT_FALSE(s.ctrl.update(q, std::nan("")));
  EXPECT_EQ(s.ctrl.fault(), Fault::TimeInvalid);
  EXPECT_STREQ(liesvf::to_string(s.ctrl.fault()), "time_invalid");
}

TEST(Faults, FieldFailure) {
  const Robot r = kuka();
  auto field = std::make_shared<FlakyField>();
  VelocityController c(r, field);
  c.set_target(r.fk(kuka_goal()), 0.0);
  Vec q = kuka_goal();
  q(1) += 0.2;
  ASSERT_TRUE(c.update(q, 0.0));
  for (auto mode : {FlakyField::ReturnFalse, FlakyField::ReturnNaN}) {
    field->mode = mode;
    EXPECT_FALSE(c.update(q, 0.0));
    EXPECT_EQ(c.fault(), Fault::FieldFailed);
    EXPECT_EQ(c.command().norm(), 0.0);
    field->mode = FlakyField::Ok;
    c.clear_fault();
    EXPECT_TRUE(c.update(q, 0.0));
  }
}

TEST(Faults, StaleTargetAndStaleState) {
  const Robot r = kuka();
  ControllerParams p;
  p.target_timeout = 0.1;
  p.state_timeout = 0.05;
  auto field = std::make_shared<LogLinearField>(1.0, 1.0, r.fk(kuka_goal()));
  VelocityController c(r, field, p);
  Vec q = kuka_goal();
  q(2) += 0.2;
  EXPECT_FALSE(c.update(q, 10.0));  // the default target was never refreshed
  EXPECT_EQ(c.fault(), Fault::TargetStale);
  c.clear_fault();
  c.set_target(r.fk(kuka_goal()), 10.0);
  EXPECT_TRUE(c.update(q, 10.05));
  EXPECT_TRUE(c.update(q, 10.09));
  EXPECT_FALSE(c.update(q, 10.2));
  EXPECT_EQ(c.fault(), Fault::TargetStale);
  EXPECT_EQ(c.command().norm(), 0.0);
  c.clear_fault();
  c.set_target(r.fk(kuka_goal()), 10.2);
  EXPECT_TRUE(c.update(q, 10.21, 10.2));
  EXPECT_FALSE(c.update(q, 10.25, 10.19));  // state measured 60 ms ago
  EXPECT_EQ(c.fault(), Fault::StateStale);
  EXPECT_THROW(c.set_target(Mat4::Zero(), 0.0), liesvf::DomainError);
  EXPECT_THROW(c.set_target(Mat4::Identity(), std::nan("")), liesvf::DomainError);
}

TEST(Faults, UnconfiguredAndBadParams) {
  VelocityController c;
  EXPECT_FALSE(c.update(Vec::Zero(7), 0.0));
  EXPECT_EQ(c.fault(), Fault::NotConfigured);
  const Robot r = kuka();
  auto f = std::make_shared<LogLinearField>(1.0, 1.0);
  EXPECT_THROW(c.configure(r, std::shared_ptr<liesvf::TaskSpaceField>(), {}), liesvf::DomainError);
  auto bad = [&](auto edit) {
    ControllerParams p;
    edit(p);
    c.configure(r, f, p);
  };
  EXPECT_THROW(bad([](ControllerParams& p) { p.damping = -1; }), liesvf::DomainError);
  EXPECT_THROW(bad([](ControllerParams& p) { p.singular_threshold = 0; }), liesvf::DomainError);
  EXPECT_THROW(bad([](ControllerParams& p) { p.velocity_scale = 1.5; }), liesvf::DomainError);
  EXPECT_THROW(bad([](ControllerParams& p) { p.period = 0; }), liesvf::DomainError);
  EXPECT_THROW(bad([](ControllerParams& p) { p.state_timeout = std::nan(""); }), liesvf::DomainError);
  EXPECT_THROW(bad([](ControllerParams& p) { p.position_margin = 3.0; }), liesvf::DomainError);
  EXPECT_THROW(bad([](ControllerParams& p) { p.limit_avoidance_gain = -1; }), liesvf::DomainError);
  EXPECT_THROW(bad([](ControllerParams& p) { p.limit_avoidance_zone = 0; }), liesvf::DomainError);
  EXPECT_THROW(bad([](ControllerParams& p) { p.limit_avoidance_zone = 0.6; }), liesvf::DomainError);
  EXPECT_THROW(bad([](ControllerParams& p) { p.limit_avoidance_gain = std::nan(""); }), liesvf::DomainError);
  EXPECT_THROW(bad([](ControllerParams& p) { p.home = Vec::Zero(3); }), liesvf::ShapeError);
  EXPECT_THROW(bad([](ControllerParams& p) { p.velocity_limits = Vec::Zero(7); }), liesvf::DomainError);
  EXPECT_FALSE(c.configured());
  EXPECT_NO_THROW(bad([](ControllerParams&) {}));
  EXPECT_TRUE(c.configured());
}

// ---- real time ----------------------------------------------------------------------------------------------

TEST(RealTime, UpdateAllocatesNothing) {
  const Robot r = kuka();
  const auto& L = r.limits();
  ControllerParams p;
  p.nullspace_gain = 1.0;
  p.limit_avoidance_gain = 1.0;  // the random q below visit the bands
  p.position_margin = 0.01;
  p.max_linear_speed = 0.2;
  auto field = std::make_shared<LogLinearField>(2.0, 2.0, r.fk(kuka_goal()));
  VelocityController c(r, field, p);
  std::vector<Vec> qs;
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int k = 0; k < 200; ++k) {
    Vec q(7);
    for (int i = 0; i < 7; ++i) q(i) = 0.99 * L.upper(i) * u(rng);
    if (k % 5 == 0) q(3) = L.lower(3);  // the locking / re-solve path
    if (k % 7 == 0) q.setZero();        // the singular path
    qs.push_back(q);
  }
  Vec qnan = qs[0];
  qnan(0) = std::nan("");
  ASSERT_TRUE(c.update(qs[0], 0.0));  // warm-up outside the counted region
  long faults = 0;
  g_allocations = 0;
  g_counting = true;
  for (int rep = 0; rep < 10; ++rep)
    for (const Vec& q : qs) faults += !c.update(q, 0.0);
  c.update(qnan, 0.0);  // the fault path
  c.clear_fault();
  c.update(qs[1], 0.0);
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_EQ(faults, 0);
  // The hook itself works: a vector allocation is seen.
  g_allocations = 0;
  g_counting = true;
  { std::vector<double> v(100); v[0] = 1; asm volatile("" : : "r"(v.data()) : "memory"); }
  g_counting = false;
  EXPECT_GT(g_allocations.load(), 0);
}

TEST(RealTime, SimStepAllocatesNothing) {
  const Robot r = kuka();
  liesvf::SimParams sp;
  sp.actuator_time_constant = 0.01;
  sp.position_noise_std = 1e-4;
  sp.velocity_noise_std = 1e-4;
  liesvf::Sim sim(r, kuka_goal(), sp);
  const Vec cmd = Vec::Constant(7, 0.1);
  sim.step(cmd, 0.002);
  g_allocations = 0;
  g_counting = true;
  for (int k = 0; k < 1000; ++k) sim.step(cmd, 0.002);
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
}

TEST(RealTime, UpdateCostKuka) {
  const Robot r = kuka();
  auto field = std::make_shared<LogLinearField>(2.0, 2.0, r.fk(kuka_goal()));
  for (bool null : {false, true}) {
    ControllerParams p;
    if (null) p.nullspace_gain = 1.0;
    VelocityController c(r, field, p);
    Vec q = kuka_goal();
    q(1) += 0.3;
    std::vector<double> us;
    const int N = 20000;
    us.reserve(N);
    for (int k = 0; k < N; ++k) {
      q(0) = 0.3 + 0.2 * std::sin(1e-3 * k);
      const auto t0 = std::chrono::steady_clock::now();
      c.update(q, 0.0);
      const auto t1 = std::chrono::steady_clock::now();
      us.push_back(std::chrono::duration<double, std::micro>(t1 - t0).count());
    }
    std::sort(us.begin(), us.end());
    std::printf("[timing] VelocityController::update, 7-DoF%s: median %.2f us, p99 %.2f us, max %.2f us (%d calls)\n",
                null ? " + null space" : "", us[N / 2], us[static_cast<size_t>(0.99 * N)], us.back(), N);
    EXPECT_TRUE(c.command().allFinite());
  }
}

}  // namespace
