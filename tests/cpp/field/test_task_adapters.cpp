// The SE(3) and SE(2) task-space adapters (liesvf/field/task_adapters.hpp): the twist is the field's velocity
// (SE(2): lifted into the x, y, yaw rows, the 4x4 pose projected onto the plane), and poses they refuse.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <memory>
#include <random>

#include "liesvf/errors.hpp"
#include "liesvf/field/task_adapters.hpp"
#include "liesvf/field/vector_field.hpp"
#include "field_test_helpers.hpp"

using liesvf::Group;
using liesvf::ModelError;
using liesvf::VectorField;
using Vector = VectorField::Vector;
using namespace liesvf_test;  // field_test_helpers.hpp

TEST(VectorField, SE3AdapterIsTheTaskSpaceField) {
  std::mt19937 gen(27);
  const VectorField f = field_for(Group::SE3, 29);
  VectorField::Workspace ws(f);
  const std::shared_ptr<liesvf::TaskSpaceField> tf = liesvf::make_task_field(f);
  EXPECT_EQ(Eigen::MatrixXd(tf->default_target()), f.target());
  const Eigen::Matrix4d T2 = random_target(Group::SE3, gen);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::Matrix4d x = random_pose(Group::SE3, T2, bounds_of(f), gen, 1.3);
    liesvf::Vector6d tw;
    ASSERT_TRUE(tf->twist(x, T2, tw));
    EXPECT_LE(rel_err(tw, f.velocity(ws, x, T2)), 0.0);
  }
  liesvf::Vector6d tw = liesvf::Vector6d::Constant(7);
  Eigen::Matrix4d bad = T2;
  bad(0, 3) = NAN;
  EXPECT_FALSE(tf->twist(bad, T2, tw));
  EXPECT_FALSE(tf->twist(T2, bad, tw));
  bad = T2;
  bad(0, 0) *= 1.01;
  EXPECT_FALSE(tf->twist(bad, T2, tw));
  EXPECT_THROW(liesvf::make_task_field(field_for(Group::SO3)), ModelError);
  EXPECT_THROW(liesvf::SE3FieldAdapter(field_for(Group::SE2)), ModelError);
}

namespace {
// An SE(2) pose lifted to 4x4 (rotation about z, z = z0), then tilted by `tilt` (a rotation about the tool's x
// axis: the heading in the plane is unchanged).
Eigen::Matrix4d lift_se2(const Eigen::MatrixXd& h, double z0 = 0.0, double tilt = 0.0) {
  Eigen::Matrix4d X = Eigen::Matrix4d::Identity();
  X.topLeftCorner<2, 2>() = h.topLeftCorner<2, 2>();
  X(0, 3) = h(0, 2);
  X(1, 3) = h(1, 2);
  X(2, 3) = z0;
  X.topLeftCorner<3, 3>() = X.topLeftCorner<3, 3>() * exp3(Eigen::Vector3d(tilt, 0, 0));
  return X;
}
}  // namespace

TEST(VectorField, SE2AdapterIsTheTaskSpaceField) {
  std::mt19937 gen(41);
  const VectorField f = field_for(Group::SE2, 43);
  VectorField::Workspace ws(f);
  const std::shared_ptr<liesvf::TaskSpaceField> tf = liesvf::make_task_field(f);
  ASSERT_NE(dynamic_cast<liesvf::SE2FieldAdapter*>(tf.get()), nullptr);
  EXPECT_EQ(tf->default_target(), lift_se2(f.target()));
  const Eigen::MatrixXd T2 = random_target(Group::SE2, gen);
  std::uniform_real_distribution<double> u(-1, 1);
  for (int trial = 0; trial < 20; ++trial) {
    const Eigen::MatrixXd x = random_pose(Group::SE2, T2, bounds_of(f), gen, 1.3);
    const Vector v = f.velocity(ws, x, T2);
    liesvf::Vector6d tw;
    // lifted exactly: the twist is the field's velocity in the x, y, yaw rows, zero elsewhere
    ASSERT_TRUE(tf->twist(lift_se2(x), lift_se2(T2), tw));
    EXPECT_EQ(tw(0), v(0));
    EXPECT_EQ(tw(1), v(1));
    EXPECT_EQ(tw(5), v(2));
    EXPECT_EQ(tw(2), 0.0);
    EXPECT_EQ(tw(3), 0.0);
    EXPECT_EQ(tw(4), 0.0);
    // projection: a height and a tilt about the tool's x axis change nothing
    liesvf::Vector6d tw2;
    ASSERT_TRUE(tf->twist(lift_se2(x, 0.3 * u(gen), 0.4 * u(gen)), lift_se2(T2, 0.2 * u(gen), 0.1), tw2));
    EXPECT_LE(rel_err(tw2, tw), 1e-12);
    // finite differences: moving the 4x4 pose along the twist (p += v dt, R <- Exp(w dt) R) moves its projection
    // by the field's velocity
    const double dt = 1e-6;
    Eigen::Matrix4d X = lift_se2(x);
    Eigen::Matrix4d Xp = X;
    Xp.block<3, 1>(0, 3) += tw.head<3>() * dt;
    Xp.topLeftCorner<3, 3>() = exp3(tw.tail<3>() * dt) * X.topLeftCorner<3, 3>();
    Eigen::Matrix3d a, b;
    ASSERT_TRUE(liesvf::SE2FieldAdapter::project(X, a));
    ASSERT_TRUE(liesvf::SE2FieldAdapter::project(Xp, b));
    const Eigen::Vector3d fd((b(0, 2) - a(0, 2)) / dt, (b(1, 2) - a(1, 2)) / dt,
                             std::atan2(b(1, 0), b(0, 0)) - std::atan2(a(1, 0), a(0, 0)));
    const double fd_yaw = std::remainder(fd(2), 2 * kPi) / dt;
    EXPECT_NEAR(fd(0), v(0), 1e-6 * std::max(1.0, v.norm()));
    EXPECT_NEAR(fd(1), v(1), 1e-6 * std::max(1.0, v.norm()));
    EXPECT_NEAR(fd_yaw, v(2), 1e-6 * std::max(1.0, v.norm()));
  }
  liesvf::Vector6d tw = liesvf::Vector6d::Constant(7);
  const Eigen::Matrix4d H = lift_se2(T2);
  Eigen::Matrix4d bad = H;
  bad(0, 3) = NAN;
  EXPECT_FALSE(tf->twist(bad, H, tw));
  EXPECT_FALSE(tf->twist(H, bad, tw));
  bad = H;
  bad(0, 0) *= 1.01;  // not a rotation
  EXPECT_FALSE(tf->twist(bad, H, tw));
  bad = H;
  bad(3, 0) = 0.5;  // not homogeneous
  EXPECT_FALSE(tf->twist(bad, H, tw));
  bad = Eigen::Matrix4d::Identity();
  bad.topLeftCorner<3, 3>() = exp3(Eigen::Vector3d(0, kPi / 2, 0));  // tool x axis along -z: no heading
  EXPECT_FALSE(tf->twist(bad, H, tw));
  EXPECT_TRUE((tw.array() == 7.0).all());
  EXPECT_THROW(liesvf::SE2FieldAdapter(field_for(Group::SE3)), ModelError);
  EXPECT_THROW(liesvf::make_task_field(field_for(Group::S2)), ModelError);
}

