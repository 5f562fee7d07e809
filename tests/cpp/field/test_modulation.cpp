// ModulatedField (liesvf/field/modulated_field.hpp) on SE3, SE2 and S2: beyond the influence the field's velocity
// exactly; on every obstacle's safe boundary no velocity into it, for each primitive and for two obstacles at once;
// the modulation continuous across the influence shell and the inward/outward switch; never faster than the field;
// the rollout = the test's own loop of velocity() and exact group motion; random starts never enter and reach;
// bad groups, options and targets -> typed errors; modulate() allocation-free.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "alloc_counter.hpp"
#include "field_test_helpers.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/modulated_field.hpp"
#include "liesvf/field/vector_field.hpp"
#include "liesvf/scene/scene.hpp"
#include "spline_test_helpers.hpp"

using liesvf::Box;
using liesvf::Capsule;
using liesvf::Cylinder;
using liesvf::DomainError;
using liesvf::Group;
using liesvf::ModelError;
using liesvf::ModulatedField;
using liesvf::ModulationOptions;
using liesvf::Obstacle;
using liesvf::Plane;
using liesvf::RolloutOptions;
using liesvf::Scene;
using liesvf::Sphere;
using liesvf::VectorField;
using namespace liesvf_test;

namespace {

constexpr double kInfluence = 0.1;

// A pose of group g with tool point p (SE2: p's x, y; S2: p normalised) and a random rotation.
Eigen::MatrixXd pose_with_point(Group g, const Eigen::Vector3d& p, std::mt19937& gen) {
  if (g == Group::S2) return Eigen::MatrixXd(p.normalized());
  std::uniform_real_distribution<double> angle(-M_PI, M_PI);
  if (g == Group::SE2) {
    Eigen::MatrixXd x = Eigen::MatrixXd::Identity(3, 3);
    x.topLeftCorner<2, 2>() = rot2(angle(gen));
    x.block<2, 1>(0, 2) = p.head<2>();
    return x;
  }
  Eigen::MatrixXd x = Eigen::MatrixXd::Identity(4, 4);
  x.topLeftCorner<3, 3>() = random_rotation(gen);
  x.block<3, 1>(0, 3) = p;
  return x;
}

VectorField::Vector random_velocity(int m, std::mt19937& gen) {
  std::normal_distribution<double> n(0.0, 1.0);
  VectorField::Vector v(m);
  for (int i = 0; i < m; ++i) v(i) = n(gen);
  return v;
}

// A field of group g with its target at the origin's position (SE) or the north pole (S2).
VectorField field_at_origin(Group g, unsigned seed) {
  SplineSpec s;
  s.group = g;
  s.seed = seed;
  s.target = identity_target(g);
  return spline_field(g, seed, s);
}

// One obstacle of each type, 0.3-0.5 m from the origin (where the SE fields' targets are).
std::vector<Obstacle> one_of_each() {
  return {Sphere{{0.4, 0.0, 0.0}, 0.1},
          Box{{0.0, 0.4, 0.0}, {0.1, 0.05, 0.2}, exp3(Eigen::Vector3d(0.3, -0.2, 0.5))},
          Capsule{{-0.4, -0.1, -0.1}, {-0.4, 0.1, 0.1}, 0.05},
          Cylinder{{0.1, -0.4, -0.1}, {-0.1, -0.4, 0.1}, 0.06},
          Plane{{0.0, 0.0, -0.3}, Eigen::Vector3d(0.1, 0.2, 1.0).normalized()}};
}

// Points on obstacle k's safe boundary (signed distance = offset): a random point moved along its gradient (exact
// for a convex obstacle: the nearest point stays the nearest along that ray).
Eigen::Vector3d boundary_point(const Scene& s, std::size_t k, double offset, std::mt19937& gen) {
  std::uniform_real_distribution<double> u(-0.7, 0.7);
  for (;;) {
    const Eigen::Vector3d p(u(gen), u(gen), u(gen));
    Eigen::Vector3d grad;
    const double d = s.obstacle_distance(k, p, grad);
    if (d <= 0.01) continue;  // outside, away from the medial axis inside
    return p - (d - offset) * grad;
  }
}

}  // namespace

TEST(Modulation, BeyondTheInfluenceTheFieldIsUnchanged) {
  std::mt19937 gen(1);
  for (Group g : {Group::SE3, Group::SE2, Group::S2}) {
    const VectorField f = field_at_origin(g, 2);
    const Scene scene(g == Group::S2 ? std::vector<Obstacle>{Sphere{Eigen::Vector3d(1, 0, 0), 0.4}} : one_of_each(),
                      0.02);
    const ModulatedField mf(f, scene, {0.01, kInfluence});
    VectorField::Workspace ws(f);
    int far = 0, near = 0;
    for (int i = 0; i < 400; ++i) {
      const Eigen::MatrixXd x = random_pose(g, f.target(), bounds_of(f), gen);
      const VectorField::Vector v = f.velocity(ws, x), w = mf.velocity(ws, x);
      if (mf.clearance(x) >= kInfluence) {
        ++far;
        EXPECT_EQ(v, w) << liesvf::group_name(g);
      } else {
        ++near;
        if (g != Group::S2) {
          const int r = g == Group::SE3 ? 3 : 1;  // the rotation rate is the field's
          EXPECT_EQ(v.tail(r), w.tail(r));
        }
      }
    }
    EXPECT_GT(far, 50) << liesvf::group_name(g);
    EXPECT_GT(near, 5) << liesvf::group_name(g);
  }
}

TEST(Modulation, NoVelocityIntoAnObstacleOnItsBoundary) {
  std::mt19937 gen(2);
  const VectorField f = field_at_origin(Group::SE3, 3);
  const double margin = 0.02, tool = 0.01;
  for (const Obstacle& o : one_of_each()) {
    const Scene scene({o}, margin);
    const ModulatedField mf(f, scene, {tool, kInfluence});
    int inward = 0;
    for (int i = 0; i < 300; ++i) {
      const Eigen::Vector3d p = boundary_point(scene, 0, margin + tool, gen);
      const Eigen::MatrixXd x = pose_with_point(Group::SE3, p, gen);
      Eigen::Vector3d n;
      scene.obstacle_distance(0, p, n);
      VectorField::Vector v = random_velocity(6, gen);
      inward += n.dot(v.head<3>()) < 0;
      const double c = mf.modulate(x, v);
      EXPECT_NEAR(c, 0.0, 1e-12) << obstacle_type_name(o);
      EXPECT_GE(n.dot(v.head<3>()), -1e-12 * v.norm()) << obstacle_type_name(o);
    }
    EXPECT_GT(inward, 100) << obstacle_type_name(o);  // the property was tested, not only met
  }
}

TEST(Modulation, NoVelocityIntoEitherOfTwoNearObstacles) {
  // A sphere 0.05 m above a plane: between them both are within the influence; on either boundary (clearance 0)
  // the other's weight is 0 and no velocity goes into the one touched.
  std::mt19937 gen(3);
  const VectorField f = field_at_origin(Group::SE3, 4);
  const Scene scene({Sphere{{0.4, 0.0, 0.0}, 0.1}, Plane{{0.0, 0.0, -0.15}, Eigen::Vector3d::UnitZ()}}, 0.0);
  const ModulatedField mf(f, scene, {0.0, kInfluence});
  for (std::size_t k = 0; k < 2; ++k) {
    for (int i = 0; i < 300; ++i) {
      Eigen::Vector3d p = boundary_point(scene, k, 0.0, gen);
      if (scene.distance(p) < -1e-12) continue;  // inside the other obstacle
      const Eigen::MatrixXd x = pose_with_point(Group::SE3, p, gen);
      Eigen::Vector3d n;
      scene.obstacle_distance(k, p, n);
      VectorField::Vector v = random_velocity(6, gen);
      mf.modulate(x, v);
      EXPECT_GE(n.dot(v.head<3>()), -1e-12 * v.norm()) << "obstacle " << k;
    }
  }
}

TEST(Modulation, OnThePlaneAndOnTheSphereTheBoundaryHoldsToo) {
  std::mt19937 gen(4);
  // SE2: a vertical capsule through the plane (its cross-section a disc of radius 0.1 at (0.3, 0.2)).
  {
    const VectorField f = field_at_origin(Group::SE2, 5);
    const Scene scene({Capsule{{0.3, 0.2, -1.0}, {0.3, 0.2, 1.0}, 0.1}}, 0.01);
    const ModulatedField mf(f, scene, {0.0, kInfluence});
    for (int i = 0; i < 300; ++i) {
      const double t = std::uniform_real_distribution<double>(-M_PI, M_PI)(gen);
      const Eigen::Vector3d p(0.3 + 0.11 * std::cos(t), 0.2 + 0.11 * std::sin(t), 0.0);
      const Eigen::MatrixXd x = pose_with_point(Group::SE2, p, gen);
      VectorField::Vector v = random_velocity(3, gen);
      const double c = mf.modulate(x, v);
      EXPECT_NEAR(c, 0.0, 1e-12);
      EXPECT_GE(Eigen::Vector2d(std::cos(t), std::sin(t)).dot(v.head<2>()), -1e-12 * v.norm());
    }
  }
  // S2: a cap of angular radius 0.5 rad around c (a ball of radius 2 sin(0.25) centred on the sphere).
  {
    const VectorField f = field_at_origin(Group::S2, 6);
    const Eigen::Vector3d c = Eigen::Vector3d(1.0, 0.3, 0.2).normalized();
    const Scene scene({Sphere{c, 2 * std::sin(0.25)}}, 0.0);
    const ModulatedField mf(f, scene, {0.0, kInfluence});
    const Eigen::Vector3d e1 = c.unitOrthogonal(), e2 = c.cross(e1);
    for (int i = 0; i < 300; ++i) {
      const double t = std::uniform_real_distribution<double>(-M_PI, M_PI)(gen);
      const Eigen::Vector3d dir = std::cos(t) * e1 + std::sin(t) * e2;
      const Eigen::Vector3d p = std::cos(0.5) * c + std::sin(0.5) * dir;  // on the cap's boundary
      VectorField::Vector v = random_velocity(3, gen);
      v -= v.dot(p) * p;  // tangent
      const Eigen::Vector3d away = std::cos(0.5) * dir - std::sin(0.5) * c;  // tangent, away from the cap
      const double cl = mf.modulate(Eigen::MatrixXd(p), v);
      EXPECT_NEAR(cl, 0.0, 1e-12);
      EXPECT_GE(away.dot(v), -1e-12 * v.norm());
      EXPECT_NEAR(v.dot(p), 0.0, 1e-12);  // still tangent
    }
  }
}

TEST(Modulation, ContinuousAndNeverFaster) {
  std::mt19937 gen(5);
  const VectorField f = field_at_origin(Group::SE3, 7);
  const Scene scene(one_of_each(), 0.02);
  const ModulatedField mf(f, scene, {0.0, kInfluence});
  std::uniform_real_distribution<double> u(-0.7, 0.7);
  for (int i = 0; i < 2000; ++i) {
    const Eigen::MatrixXd x = pose_with_point(Group::SE3, Eigen::Vector3d(u(gen), u(gen), u(gen)), gen);
    const VectorField::Vector v = random_velocity(6, gen);
    VectorField::Vector w = v;
    mf.modulate(x, w);
    EXPECT_LE(w.head<3>().norm(), v.head<3>().norm() * (1 + 1e-15));
    // a small change of the pose or of the velocity changes the result a little (Lipschitz-small)
    Eigen::MatrixXd y = x;
    y.block<3, 1>(0, 3) += 1e-9 * Eigen::Vector3d(u(gen), u(gen), u(gen));
    VectorField::Vector wy = v, wv = v + 1e-9 * random_velocity(6, gen);
    mf.modulate(y, wy);
    VectorField::Vector wv_mod = wv;
    mf.modulate(x, wv_mod);
    EXPECT_LT((wy - w).norm(), 1e-6 * (1 + v.norm()));
    EXPECT_LT((wv_mod - w).norm(), 1e-6 * (1 + v.norm()));
  }
  // the inward / outward switch: a velocity along the tangent plane, tilted by +-1e-10
  Eigen::Vector3d n;
  const Eigen::Vector3d p(0.55, 0.0, 0.0);  // 0.05 m from the sphere of one_of_each(), 0.03 m clearance
  scene.obstacle_distance(0, p, n);
  const Eigen::MatrixXd x = pose_with_point(Group::SE3, p, gen);
  VectorField::Vector a = VectorField::Vector::Zero(6), b = a;
  a.head<3>() = Eigen::Vector3d::UnitY() + 1e-10 * n;
  b.head<3>() = Eigen::Vector3d::UnitY() - 1e-10 * n;
  mf.modulate(x, a);
  mf.modulate(x, b);
  EXPECT_LT((a - b).norm(), 3e-10);
}

TEST(Modulation, RolloutIsTheLoopOfVelocityAndMotion) {
  std::mt19937 gen(6);
  for (Group g : {Group::SE3, Group::SE2, Group::S2}) {
    const VectorField f = field_at_origin(g, 8);
    const Scene scene(g == Group::S2 ? std::vector<Obstacle>{Sphere{Eigen::Vector3d(0.6, 0.8, 0.0), 0.5}}
                                     : std::vector<Obstacle>{Sphere{{0.3, 0.2, 0.0}, 0.1}},
                      0.0);
    const ModulatedField mf(f, scene, {0.0, kInfluence});
    std::vector<double> x0;
    std::vector<Eigen::MatrixXd> starts;
    while (starts.size() < 6) {
      const Eigen::MatrixXd x = random_pose(g, f.target(), bounds_of(f), gen);
      if (mf.clearance(x) <= 0) continue;
      starts.push_back(x);
      const std::vector<double> r = row_major(x);
      x0.insert(x0.end(), r.begin(), r.end());
    }
    RolloutOptions o;
    o.dt = 0.01;
    o.steps = 150;
    const liesvf::RolloutResult res = mf.rollout(x0.data(), starts.size(), o);
    ASSERT_EQ(res.min_clearance.size(), starts.size());
    VectorField::Workspace ws(f);
    const int per = f.pose_rows() * f.pose_cols();
    for (std::size_t s = 0; s < starts.size(); ++s) {
      Eigen::MatrixXd x = starts[s];
      double least = mf.clearance(x);
      for (int k = 0; k < o.steps; ++k) {
        x = move(g, x, mf.velocity(ws, x), o.dt);
        least = std::min(least, mf.clearance(x));
      }
      const std::vector<double> got(res.final_poses.begin() + s * per, res.final_poses.begin() + (s + 1) * per);
      const std::vector<double> want = row_major(x);
      for (int i = 0; i < per; ++i) EXPECT_NEAR(got[i], want[i], 1e-11) << liesvf::group_name(g) << " start " << s;
      EXPECT_NEAR(res.min_clearance[s], least, 1e-12);
    }
  }
}

TEST(Modulation, RandomStartsNeverEnterAndReachTheTarget) {
  std::mt19937 gen(7);
  const VectorField f = field_at_origin(Group::SE3, 9);
  const Scene scene(one_of_each(), 0.02);
  const ModulatedField mf(f, scene, {0.01, kInfluence});
  ASSERT_GT(mf.target_clearance(), kInfluence);  // the target keeps the field's exact stability
  std::vector<double> x0;
  int n = 0;
  while (n < 100) {
    const Eigen::MatrixXd x = random_pose(Group::SE3, f.target(), bounds_of(f), gen);
    if (mf.clearance(x) <= 0) continue;
    const std::vector<double> r = row_major(x);
    x0.insert(x0.end(), r.begin(), r.end());
    ++n;
  }
  RolloutOptions o;
  o.dt = 0.01;
  o.steps = 2000;
  o.tolerance = 1e-3;
  o.max_step = 0.01;
  const liesvf::RolloutResult res = mf.rollout(x0.data(), n, o);
  int reached = 0;
  for (int s = 0; s < n; ++s) {
    EXPECT_GE(res.min_clearance[s], 0.0) << "start " << s << " entered an obstacle's margin";
    EXPECT_FALSE(res.non_finite[s]);
    reached += std::isfinite(res.arrival_time[s]);
  }
  EXPECT_GE(reached, n * 95 / 100) << reached << " of " << n << " reached the target";
}

TEST(Modulation, BadGroupsOptionsAndTargetsAreTypedErrors) {
  const Scene scene({Sphere{{0.4, 0.0, 0.0}, 0.1}}, 0.02);
  EXPECT_THROW(ModulatedField(field_for(Group::SO3, 1), scene), ModelError);
  EXPECT_THROW(ModulatedField(field_for(Group::SO2, 1), scene), ModelError);
  const VectorField f = field_at_origin(Group::SE3, 10);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (ModulationOptions o : {ModulationOptions{-0.01, 0.1}, ModulationOptions{nan, 0.1}, ModulationOptions{0, 0},
                              ModulationOptions{0, -1}, ModulationOptions{0, nan},
                              ModulationOptions{0, std::numeric_limits<double>::infinity()}})
    EXPECT_THROW(ModulatedField(f, scene, o), DomainError) << o.tool_radius << " " << o.influence;
  try {
    ModulatedField(f, Scene({Plane{{0, 0, 0.5}, {1, 0, 0}}, Sphere{{0.0, 0.0, 0.05}, 0.1}}, 0.0));
    ADD_FAILURE() << "a target inside an obstacle was accepted";
  } catch (const ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("obstacle 1 (sphere)"), std::string::npos) << e.what();
  }
  const ModulatedField mf(f, scene, {0.0, kInfluence});
  Eigen::MatrixXd bad_target = f.target();
  bad_target.block<3, 1>(0, 3) = Eigen::Vector3d(0.4, 0.0, 0.05);  // inside the sphere
  VectorField::Workspace ws(f);
  EXPECT_THROW(mf.velocity(ws, f.target(), bad_target), ModelError);
  const std::vector<double> x0 = row_major(f.target());
  EXPECT_THROW(mf.rollout(x0.data(), 1, RolloutOptions{}, bad_target), ModelError);
  Eigen::MatrixXd nan_pose = f.target();
  nan_pose(0, 3) = nan;
  EXPECT_THROW(mf.clearance(nan_pose), DomainError);
  VectorField::Vector v = VectorField::Vector::Ones(6);
  EXPECT_TRUE(std::isnan(mf.modulate(nan_pose, v)));
  EXPECT_TRUE(v.array().isNaN().all());  // nothing moves on a pose that is not one
}

TEST(Modulation, ModulateDoesNotAllocate) {
  if (!liesvf_test::kMallocHooked) GTEST_LOG_(INFO) << "no malloc hook on this platform: counting operator new only";
  const VectorField f = field_at_origin(Group::SE3, 11);
  const ModulatedField mf(f, Scene(one_of_each(), 0.02), {0.01, kInfluence});
  Eigen::MatrixXd x = f.target();
  x.block<3, 1>(0, 3) = Eigen::Vector3d(0.52, 0.0, 0.0);  // within the sphere's influence
  VectorField::Vector v = VectorField::Vector::Ones(6);
  v(0) = -1;
  const long n = liesvf_test::allocations_during([&] {
    for (int i = 0; i < 100; ++i) mf.modulate(x, v);
  });
  EXPECT_EQ(n, 0);
}
