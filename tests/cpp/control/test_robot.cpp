// Robot (URDF -> chain) and Kinematics: FK/Jacobian against finite differences of FK, against KDL's solvers on
// the chain we build, URDF origin/axis semantics against poses built independently here, limits against the
// numbers written in the URDF files, typed errors for bad URDFs, and no allocation in the real-time calls.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdlib>
#include <kdl/chainfksolverpos_recursive.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#include <limits>
#include <new>
#include <random>
#include <string>
#include <vector>

#include "liesvf/control/robot.hpp"
#include "liesvf/errors.hpp"

#include "alloc_counter.hpp"

using liesvf_test::g_allocations;
using liesvf_test::g_counting;

namespace {

using liesvf::Kinematics;
using liesvf::Robot;
using Jac = Eigen::Matrix<double, 6, Eigen::Dynamic>;

const std::string kRepo = LIESVF_SOURCE_DIR;
const std::string kData = std::string(LIESVF_TEST_DATA_DIR) + "/urdf/";
constexpr double kInf = std::numeric_limits<double>::infinity();

Robot kuka() { return Robot::from_urdf_file(kRepo + "/urdf/kuka_lwr4.urdf", "world", "R_endeffector_link"); }
Robot planar() { return Robot::from_urdf_file(kRepo + "/urdf/planar5_robot.urdf", "world", "link_ee"); }
Robot tree_a() { return Robot::from_urdf_file(kData + "tree.urdf", "torso", "tip_a"); }

Eigen::Vector3d so3_log(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.angle() * aa.axis();
}

Eigen::VectorXd random_q(const Robot& r, std::mt19937& gen) {
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Eigen::VectorXd q(r.dof());
  for (int i = 0; i < r.dof(); ++i) {
    const double lo = std::isfinite(r.limits().lower[i]) ? r.limits().lower[i] : -3.0;
    const double hi = std::isfinite(r.limits().upper[i]) ? r.limits().upper[i] : 3.0;
    q[i] = 0.5 * (lo + hi) + 0.5 * (hi - lo) * u(gen);
  }
  return q;
}

bool is_rigid(const Eigen::Matrix4d& T, double tol) {
  const Eigen::Matrix3d R = T.topLeftCorner<3, 3>();
  return (R.transpose() * R - Eigen::Matrix3d::Identity()).norm() < tol && std::abs(R.determinant() - 1) < tol &&
         T.row(3).isApprox(Eigen::RowVector4d(0, 0, 0, 1));
}

// Central differences of FK: position directly, rotation through Log(R(q+h) R(q-h)^T) (base-frame angular
// velocity, as the Jacobian's angular rows).
Jac fd_jacobian(const Robot& r, const Eigen::VectorXd& q, double h) {
  Jac J(6, r.dof());
  for (int i = 0; i < r.dof(); ++i) {
    Eigen::VectorXd qp = q, qm = q;
    qp[i] += h;
    qm[i] -= h;
    const Eigen::Matrix4d Tp = r.fk(qp), Tm = r.fk(qm);
    J.col(i).head<3>() = (Tp.topRightCorner<3, 1>() - Tm.topRightCorner<3, 1>()) / (2 * h);
    J.col(i).tail<3>() = so3_log(Tp.topLeftCorner<3, 3>() * Tm.topLeftCorner<3, 3>().transpose()) / (2 * h);
  }
  return J;
}

void check_jacobian_fd(const Robot& r, unsigned seed) {
  std::mt19937 gen(seed);
  double worst = 0;
  for (int trial = 0; trial < 30; ++trial) {
    const Eigen::VectorXd q = random_q(r, gen);
    const Jac J = r.jacobian(q);
    const Jac Jfd = fd_jacobian(r, q, 1e-6);
    worst = std::max(worst, (J - Jfd).cwiseAbs().maxCoeff());
    ASSERT_TRUE(is_rigid(r.fk(q), 1e-12));
  }
  EXPECT_LT(worst, 1e-8) << r.base_link() << " -> " << r.tip_link();
}

// ---- kinematics ---------------------------------------------------------------------------------------------

TEST(Robot, KukaStructureFromFile) {
  const Robot r = kuka();
  ASSERT_EQ(r.dof(), 7);
  const std::vector<std::string> names{"R_SFE", "R_SAA", "R_HR", "R_EB", "R_WR", "R_WFE", "R_WAA"};
  EXPECT_EQ(r.joint_names(), names);
  EXPECT_EQ(r.base_link(), "world");
  EXPECT_EQ(r.tip_link(), "R_endeffector_link");
  EXPECT_EQ(r.chain().getNrOfJoints(), 7u);
  EXPECT_EQ(r.chain().getNrOfSegments(), 9u);  // 2 fixed mounts + 7 revolute
  // Zero pose: the arm is straight along the mount's z axis, so the tool sits 0.11 + 4 * 0.2 + 0.19 + 0.078 m
  // (the joint offsets in the file) from the mount origin, which is at world + (0, 0, 1.307) + (-0.11, -0.06, 0.193).
  const Eigen::Vector3d mount(-0.11, -0.06, 1.307 + 0.193);
  const Eigen::Matrix4d T0 = r.fk(Eigen::VectorXd::Zero(7));
  EXPECT_NEAR((T0.topRightCorner<3, 1>() - mount).norm(), 0.11 + 4 * 0.2 + 0.19 + 0.078, 1e-12);
}

TEST(Robot, KukaLimitsFromFile) {
  const Robot r = kuka();  // limits() refers into r
  const auto& L = r.limits();
  const double big = 2.967059, small = 2.094395;
  const Eigen::VectorXd upper = (Eigen::VectorXd(7) << big, small, big, small, big, small, big).finished();
  const Eigen::VectorXd vel = (Eigen::VectorXd(7) << 1.9198621771937625, 1.9198621771937625, 2.2689280275926285,
                               2.2689280275926285, 2.2689280275926285, 3.141592653589793, 3.141592653589793)
                                  .finished();
  EXPECT_EQ(L.upper, upper);
  EXPECT_EQ(L.lower, -upper);
  EXPECT_EQ(L.velocity, vel);
}

TEST(Robot, PlanarArm) {
  const Robot r = planar();
  ASSERT_EQ(r.dof(), 5);
  EXPECT_DOUBLE_EQ(r.limits().upper[0], 2.9670597283903604);
  EXPECT_DOUBLE_EQ(r.limits().lower[0], -2.9670597283903604);
  for (int i = 1; i < 5; ++i) EXPECT_DOUBLE_EQ(r.limits().upper[i], 2.0943951023931953);
  for (int i = 0; i < 5; ++i) EXPECT_DOUBLE_EQ(r.limits().velocity[i], 2.35619449019);
  // Links 0.54, 0.48 x 3 and a 0.28 tool, all joints about z: the tool stays in the plane with yaw = sum(q).
  const Eigen::Matrix4d T0 = r.fk(Eigen::VectorXd::Zero(5));
  EXPECT_TRUE(T0.isApprox((Eigen::Matrix4d() << 1, 0, 0, 2.26, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1).finished(), 1e-14));
  std::mt19937 gen(3);
  for (int t = 0; t < 20; ++t) {
    const Eigen::VectorXd q = random_q(r, gen);
    const Eigen::Matrix4d T = r.fk(q);
    EXPECT_NEAR(T(2, 3), 0.0, 1e-15);
    EXPECT_NEAR(std::remainder(std::atan2(T(1, 0), T(0, 0)) - q.sum(), 2 * M_PI), 0.0, 1e-12);
    EXPECT_NEAR(T(2, 2), 1.0, 1e-15);
  }
}

TEST(Robot, JacobianMatchesFiniteDifferences) {
  check_jacobian_fd(kuka(), 1);
  check_jacobian_fd(planar(), 2);
  check_jacobian_fd(tree_a(), 3);
  check_jacobian_fd(Robot::from_urdf_file(kData + "tree.urdf", "root", "a4"), 4);
  check_jacobian_fd(Robot::from_urdf_file(kRepo + "/urdf/kuka_lwr4.urdf", "R_2_link", "R_6_link"), 5);
}

TEST(Robot, MatchesKdlSolversOnOwnChain) {
  for (const Robot& r : {kuka(), planar(), tree_a()}) {
    KDL::ChainFkSolverPos_recursive fk(r.chain());
    KDL::ChainJntToJacSolver jac(r.chain());
    ASSERT_EQ(static_cast<int>(r.chain().getNrOfJoints()), r.dof());
    std::mt19937 gen(7);
    for (int t = 0; t < 20; ++t) {
      const Eigen::VectorXd q = random_q(r, gen);
      KDL::JntArray jq(r.dof());
      jq.data = q;
      KDL::Frame f;
      KDL::Jacobian kj(r.dof());
      ASSERT_GE(fk.JntToCart(jq, f), 0);
      ASSERT_GE(jac.JntToJac(jq, kj), 0);
      Eigen::Matrix4d Tk = Eigen::Matrix4d::Identity();
      for (int a = 0; a < 3; ++a) {
        for (int b = 0; b < 3; ++b) Tk(a, b) = f.M(a, b);
        Tk(a, 3) = f.p(a);
      }
      EXPECT_LT((r.fk(q) - Tk).cwiseAbs().maxCoeff(), 1e-12);
      EXPECT_LT((r.jacobian(q) - kj.data).cwiseAbs().maxCoeff(), 1e-12);
    }
  }
}

TEST(Robot, OriginAndAxisSemantics) {
  // One revolute and one prismatic joint with an rpy origin and a non-unit axis, against poses built here:
  // T = [Rz(y) Ry(p) Rx(r), xyz] * motion(axis / |axis|, q).
  const double r = 0.7, p = -0.4, y = 2.2, q = 0.9;
  const Eigen::Vector3d xyz(0.3, -0.5, 1.25), axis = Eigen::Vector3d(0, 3, 4) / 5.0;
  Eigen::Matrix4d To = Eigen::Matrix4d::Identity();
  To.topLeftCorner<3, 3>() = (Eigen::AngleAxisd(y, Eigen::Vector3d::UnitZ()) *
                              Eigen::AngleAxisd(p, Eigen::Vector3d::UnitY()) *
                              Eigen::AngleAxisd(r, Eigen::Vector3d::UnitX()))
                                 .toRotationMatrix();
  To.topRightCorner<3, 1>() = xyz;
  for (const std::string type : {"revolute", "prismatic"}) {
    const std::string xml = "<robot name='one'><link name='b'/><link name='t'/><joint name='j' type='" + type +
                            "'><origin xyz='0.3 -0.5 1.25' rpy='0.7 -0.4 2.2'/><axis xyz='0 3 4'/>"
                            "<limit lower='-2' upper='2' velocity='1' effort='1'/>"
                            "<parent link='b'/><child link='t'/></joint></robot>";
    const Robot rob = Robot::from_urdf_string(xml, "b", "t");
    Eigen::Matrix4d M = Eigen::Matrix4d::Identity();
    if (type == "revolute") {
      M.topLeftCorner<3, 3>() = Eigen::AngleAxisd(q, axis).toRotationMatrix();
    } else {
      M.topRightCorner<3, 1>() = q * axis;
    }
    EXPECT_LT((rob.fk(Eigen::VectorXd::Constant(1, q)) - To * M).cwiseAbs().maxCoeff(), 1e-15) << type;
    const Eigen::Vector3d z = To.topLeftCorner<3, 3>() * axis;
    const Jac J = rob.jacobian(Eigen::VectorXd::Constant(1, q));
    if (type == "revolute") {  // the tip origin is on the axis: pure rotation
      EXPECT_LT((J.col(0) - (Eigen::Matrix<double, 6, 1>() << 0, 0, 0, z).finished()).norm(), 1e-15);
    } else {
      EXPECT_LT((J.col(0) - (Eigen::Matrix<double, 6, 1>() << z, 0, 0, 0).finished()).norm(), 1e-15);
    }
  }
}

TEST(Robot, TreeBranchLimitsAndNames) {
  const Robot r = tree_a();
  const std::vector<std::string> names{"ja1", "ja2", "ja3", "ja4", "ja5"};
  EXPECT_EQ(r.joint_names(), names);
  const auto& L = r.limits();
  EXPECT_EQ(L.lower, (Eigen::VectorXd(5) << -2.5, -0.2, -kInf, -kInf, -1).finished());
  EXPECT_EQ(L.upper, (Eigen::VectorXd(5) << 1.75, 0.45, kInf, kInf, 1).finished());
  // ja3: continuous without <limit>; ja4: continuous with velocity 4; ja5: velocity="0" (unspecified).
  EXPECT_EQ(L.velocity, (Eigen::VectorXd(5) << 1.5, 0.3, kInf, 4.0, kInf).finished());
  // Chains not containing the floating / planar joints of other branches are fine.
  EXPECT_EQ(Robot::from_urdf_file(kData + "tree.urdf", "root", "b1").dof(), 1);
  EXPECT_EQ(Robot::from_urdf_file(kData + "tree.urdf", "root", "torso").dof(), 0);
}

TEST(Robot, CopiesShareAndKinematicsOutlivesRobot) {
  std::unique_ptr<Kinematics> kin;
  const Eigen::VectorXd q = Eigen::VectorXd::LinSpaced(7, -0.5, 0.8);
  Eigen::Matrix4d expected;
  {
    const Robot r = kuka();
    expected = r.fk(q);
    kin = std::make_unique<Kinematics>(r);
  }
  Eigen::Matrix4d T;
  kin->fk(q, T);
  EXPECT_EQ(T, expected);
}

TEST(Kinematics, EqualsConvenienceCalls) {
  for (const Robot& r : {kuka(), tree_a()}) {
    Kinematics kin(r);
    EXPECT_EQ(kin.dof(), r.dof());
    std::mt19937 gen(11);
    Jac J(6, r.dof());
    Eigen::Matrix4d T, T2;
    for (int t = 0; t < 10; ++t) {
      const Eigen::VectorXd q = random_q(r, gen);
      kin.fk_and_jacobian(q, T, J);
      kin.fk(q, T2);
      EXPECT_EQ(T, r.fk(q));
      EXPECT_EQ(T2, T);
      EXPECT_EQ(J, r.jacobian(q));
    }
  }
}

TEST(Kinematics, NoAllocationOnSevenDofArm) {
  const Robot r = kuka();
  Kinematics kin(r);
  const Eigen::VectorXd q = Eigen::VectorXd::LinSpaced(7, -1.0, 1.2);
  Eigen::Matrix4d T;
  Jac J(6, 7);
  Eigen::Matrix<double, 6, 7> Jfixed;  // a fixed-size Jacobian binds to the Ref too
  kin.fk_and_jacobian(q, T, J);        // warm-up outside the counted region

  // The counter works: a convenience call (which returns a new matrix) is seen.
  g_allocations = 0;
  g_counting = true;
  const Jac Jc = r.jacobian(q);
  g_counting = false;
  EXPECT_GT(g_allocations.load(), 0);

  g_allocations = 0;
  g_counting = true;
  for (int k = 0; k < 1000; ++k) {
    kin.fk_and_jacobian(q, T, J);
    kin.fk_and_jacobian(q, T, Jfixed);
    kin.fk(q, T);
    kin.fk(q.head(7), T);
  }
  g_counting = false;
  EXPECT_EQ(g_allocations.load(), 0);
  EXPECT_EQ(J, Jc);
  EXPECT_EQ(Jfixed, Jc);

  // Timing, for the record (not asserted: shared CI machine).
  const int iters = 200000;
  Eigen::VectorXd qq = q;
  const auto t0 = std::chrono::steady_clock::now();
  for (int k = 0; k < iters; ++k) {
    qq[k % 7] += 1e-9;
    kin.fk_and_jacobian(qq, T, J);
  }
  const double ns = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / iters;
  RecordProperty("fk_and_jacobian_ns", std::to_string(ns));
  std::printf("[ info ] Kinematics::fk_and_jacobian (7 DoF): %.0f ns per call (J(0,0) = %g)\n", ns, J(0, 0));
}

// ---- errors -------------------------------------------------------------------------------------------------

TEST(RobotErrors, Files) {
  EXPECT_THROW(Robot::from_urdf_file(kData + "does_not_exist.urdf", "base", "tip"), liesvf::IoError);
  EXPECT_THROW(Robot::from_urdf_file(kData, "base", "tip"), liesvf::IoError);  // a directory
  EXPECT_THROW(Robot::from_urdf_file(kData + "bad_truncated.urdf", "base", "tip"), liesvf::FormatError);
  EXPECT_THROW(Robot::from_urdf_file(kData + "bad_unknown_type.urdf", "base", "tip"), liesvf::FormatError);
  EXPECT_THROW(Robot::from_urdf_file(kData + "bad_no_limits.urdf", "base", "tip"), liesvf::FormatError);
  // urdfdom refuses "nan" as a number, so a NaN limit never reaches the model: a format error.
  EXPECT_THROW(Robot::from_urdf_file(kData + "bad_nan_limit.urdf", "base", "tip"), liesvf::FormatError);
  try {  // urdfdom's own reason (captured from console_bridge) is in the message
    Robot::from_urdf_file(kData + "bad_nan_limit.urdf", "base", "tip");
  } catch (const liesvf::FormatError& e) {
    EXPECT_NE(std::string(e.what()).find("lower value (nan)"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Robot::from_urdf_file(kData + "bad_zero_axis.urdf", "base", "tip"), liesvf::ModelError);
  EXPECT_THROW(Robot::from_urdf_file(kData + "bad_inverted_limits.urdf", "base", "tip"), liesvf::ModelError);
  EXPECT_THROW(Robot::from_urdf_file(kData + "bad_negative_velocity.urdf", "base", "tip"), liesvf::ModelError);
  EXPECT_THROW(Robot::from_urdf_file(kData + "bad_mimic.urdf", "base", "tip"), liesvf::ModelError);
  // The bad joint is j2 (l1 -> tip): the chain base -> l1 does not contain it and loads.
  EXPECT_EQ(Robot::from_urdf_file(kData + "bad_zero_axis.urdf", "base", "l1").dof(), 1);
}

TEST(RobotErrors, Strings) {
  EXPECT_THROW(Robot::from_urdf_string("", "a", "b"), liesvf::FormatError);
  EXPECT_THROW(Robot::from_urdf_string("<robot name='x'><link name='a'/>", "a", "b"), liesvf::FormatError);
  EXPECT_THROW(Robot::from_urdf_string("<notarobot/>", "a", "b"), liesvf::FormatError);
  EXPECT_THROW(Robot::from_urdf_string("not xml at all", "a", "b"), liesvf::FormatError);
}

TEST(RobotErrors, ChainSelection) {
  const std::string f = kData + "tree.urdf";
  EXPECT_THROW(Robot::from_urdf_file(f, "nope", "tip_a"), liesvf::ModelError);
  EXPECT_THROW(Robot::from_urdf_file(f, "torso", "nope"), liesvf::ModelError);
  EXPECT_THROW(Robot::from_urdf_file(f, "", "tip_a"), liesvf::ModelError);
  EXPECT_THROW(Robot::from_urdf_file(f, "tip_a", "torso"), liesvf::ModelError);  // reversed
  EXPECT_THROW(Robot::from_urdf_file(f, "tip_a", "tip_b"), liesvf::ModelError);  // different branches
  EXPECT_THROW(Robot::from_urdf_file(f, "a3", "b1"), liesvf::ModelError);
  EXPECT_THROW(Robot::from_urdf_file(f, "torso", "torso"), liesvf::ModelError);
  EXPECT_THROW(Robot::from_urdf_file(f, "torso", "tip_b"), liesvf::ModelError);     // floating on the chain
  EXPECT_THROW(Robot::from_urdf_file(f, "root", "b_planar"), liesvf::ModelError);   // planar on the chain
  // Every failure is a liesvf::Error (one catch clause suffices for callers).
  EXPECT_THROW(Robot::from_urdf_file(f, "tip_a", "torso"), liesvf::Error);
}

TEST(RobotErrors, BadJointVectors) {
  const Robot r = kuka();
  EXPECT_THROW(r.fk(Eigen::VectorXd::Zero(6)), liesvf::ShapeError);
  EXPECT_THROW(r.jacobian(Eigen::VectorXd::Zero(8)), liesvf::ShapeError);
  Eigen::VectorXd q = Eigen::VectorXd::Zero(7);
  q[3] = std::nan("");
  EXPECT_THROW(r.fk(q), liesvf::DomainError);
  q[3] = kInf;
  EXPECT_THROW(r.jacobian(q), liesvf::DomainError);
  Kinematics kin(r);
  Eigen::Matrix4d T;
  Jac J(6, 6);
  EXPECT_THROW(kin.fk(Eigen::VectorXd::Zero(3), T), liesvf::ShapeError);
  EXPECT_THROW(kin.fk_and_jacobian(Eigen::VectorXd::Zero(7), T, J), liesvf::ShapeError);
}

}  // namespace
