// A learned field in the loop: a random SE(2) field drives the planar arm through the C++ controller and the
// simulator to the goal.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cstdio>
#include <random>
#include <string>

#include "liesvf/control/controller.hpp"
#include "liesvf/control/robot.hpp"
#include "liesvf/control/sim.hpp"
#include "liesvf/field/task_adapters.hpp"
#include "liesvf/field/vector_field.hpp"
#include "field_test_helpers.hpp"

using liesvf::Group;
using liesvf::VectorField;
using namespace liesvf_test;  // field_test_helpers.hpp

TEST(ClosedLoop, SE2FieldDrivesThePlanarArm) {
  // A random SE(2) field (stable by construction) toward a reachable planar goal drives the 5-DoF planar arm
  // through the C++ controller: the task-space rank is 3, DLS handles the zero rows (z, roll, pitch).
  const liesvf::Robot r = liesvf::Robot::from_urdf_file(std::string(LIESVF_SOURCE_DIR) + "/urdf/planar5_robot.urdf",
                                                        "world", "link_ee");
  const Eigen::VectorXd goal = (Eigen::VectorXd(5) << 0.4, 0.5, -0.6, 0.7, 0.3).finished();
  const Eigen::Matrix4d Hg = r.fk(goal);
  Eigen::Matrix3d h;
  ASSERT_TRUE(liesvf::SE2FieldAdapter::project(Hg, h));
  Spec spec;
  spec.target = h;
  spec.bounds = {1.5, 1.5};
  const VectorField f = field_for(Group::SE2, 45, spec);
  auto tf = liesvf::make_task_field(f);
  liesvf::ControllerParams p;
  p.period = 1.0 / 200.0;
  p.position_margin = 0.01;
  liesvf::VelocityController ctrl(r, tf, p);
  std::mt19937_64 rng(46);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  int converged = 0;
  const int runs = 30;
  for (int run = 0; run < runs; ++run) {
    Eigen::VectorXd q0 = goal;
    for (int i = 0; i < 5; ++i) q0(i) += u(rng);
    liesvf::Sim sim(r, q0, liesvf::SimParams());
    ctrl.configure(r, tf, p);
    liesvf::SimulateOptions opt;
    opt.rate = 200.0;
    opt.seconds = 10.0;
    const liesvf::Trajectory tr = liesvf::simulate(ctrl, sim, opt);
    for (const auto fault : tr.fault) EXPECT_EQ(fault, liesvf::Fault::None);
    const int last = tr.rows() - 1;
    // the error is measured on the 4x4 poses: a planar arm stays planar, so it is the SE(2) error
    converged += tr.position_error(last) <= 1e-3 && tr.rotation_error(last) <= 1e-3;
  }
  std::printf("[planar5 SE2 field] converged %d/%d\n", converged, runs);
  EXPECT_GE(converged, runs - 1);
}

