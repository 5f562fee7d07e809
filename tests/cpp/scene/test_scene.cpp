// The scene's signed distances (cpp/include/liesvf/scene/): each primitive against an independent computation, its
// gradient against central differences, |gradient| = 1, the surface at 0; the scene's minimum, replace, and that
// queries allocate nothing (with the time per query printed, not asserted). Checks and files: test_scene_files.cpp.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>  // cross, unitOrthogonal
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/lie/so3.hpp"
#include "liesvf/scene/scene.hpp"

using liesvf::Box;
using liesvf::Capsule;
using liesvf::Cylinder;
using liesvf::Obstacle;
using liesvf::Plane;
using liesvf::Scene;
using liesvf::Sphere;
using Eigen::Vector3d;

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
using Rng = std::mt19937_64;

double uniform(Rng& rng, double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); }
Vector3d uniform3(Rng& rng, double lo, double hi) { return {uniform(rng, lo, hi), uniform(rng, lo, hi), uniform(rng, lo, hi)}; }
Vector3d unit3(Rng& rng) {
  std::normal_distribution<double> n;
  return Vector3d(n(rng), n(rng), n(rng)).normalized();
}
// a unit vector perpendicular to u (unit)
Vector3d perp_unit(Rng& rng, const Vector3d& u) {
  const Vector3d v = unit3(rng);
  return (v - v.dot(u) * u).normalized();
}

Obstacle random_obstacle(Rng& rng, int type) {
  const Vector3d c = uniform3(rng, -1.0, 1.0);
  switch (type) {
    case 0: return Sphere{c, uniform(rng, 0.05, 0.5)};
    case 1: return Box{c, uniform3(rng, 0.05, 0.5), liesvf::so3::exp(Vector3d(uniform3(rng, -1.8, 1.8)))};
    case 2: return Capsule{c, c + uniform(rng, 0.1, 1.0) * unit3(rng), uniform(rng, 0.05, 0.3)};
    case 3: return Cylinder{c, c + uniform(rng, 0.1, 1.0) * unit3(rng), uniform(rng, 0.05, 0.4)};
    default: return Plane{c, unit3(rng)};
  }
}

// ---- independent references: distances computed another way than primitives.hpp states them ----------------------

// To a rectangle (centre f, unit axes e1, e2, half sizes h1, h2) in 3-D.
double rectangle_distance(const Vector3d& x, const Vector3d& f, const Vector3d& e1, double h1, const Vector3d& e2,
                          double h2) {
  const Vector3d v = x - f;
  return (v - std::clamp(v.dot(e1), -h1, h1) * e1 - std::clamp(v.dot(e2), -h2, h2) * e2).norm();
}
// The box as its six face rectangles: the unsigned distance is the nearest face's, the sign from the slab tests.
double box_reference(const Box& b, const Vector3d& x) {
  double best = kInf;
  bool inside = true;
  for (int k = 0; k < 3; ++k) {
    const int i = (k + 1) % 3, j = (k + 2) % 3;
    inside = inside && std::abs((x - b.center).dot(b.rotation.col(k))) < b.half_extents[k];
    for (double s : {-1.0, 1.0}) {
      const Vector3d f = b.center + s * b.half_extents[k] * b.rotation.col(k);
      best = std::min(best, rectangle_distance(x, f, b.rotation.col(i), b.half_extents[i], b.rotation.col(j),
                                               b.half_extents[j]));
    }
  }
  return inside ? -best : best;
}
// Golden-section search for the nearest point of the segment (|x - p(t)| is convex in t).
double capsule_reference(const Capsule& c, const Vector3d& x) {
  auto f = [&](double t) { return (x - (c.a + t * (c.b - c.a))).norm(); };
  const double g = (std::sqrt(5.0) - 1.0) / 2.0;
  double lo = 0.0, hi = 1.0;
  for (int it = 0; it < 200; ++it) {
    const double m1 = hi - g * (hi - lo), m2 = lo + g * (hi - lo);
    if (f(m1) < f(m2)) {
      hi = m2;  // the minimum is in [lo, m2]
    } else {
      lo = m1;
    }
  }
  return std::min({f(0.0), f(1.0), f(0.5 * (lo + hi))}) - c.radius;
}
// The cylinder as its surface: the side wall and two discs, each's nearest point in 3-D; the sign from inside tests.
double cylinder_reference(const Cylinder& c, const Vector3d& x) {
  const Vector3d u = (c.b - c.a).normalized();
  const double len = (c.b - c.a).norm();
  const double t = (x - c.a).dot(u);
  const Vector3d radial = x - c.a - t * u;
  const bool inside = radial.norm() < c.radius && t > 0.0 && t < len;
  const Vector3d er = radial.norm() > 0 ? Vector3d(radial.normalized()) : Vector3d(u.unitOrthogonal());
  const Vector3d wall = c.a + std::clamp(t, 0.0, len) * u + c.radius * er;
  double best = (x - wall).norm();
  for (const Vector3d& end : {c.a, c.b}) {
    Vector3d r = (x - end) - (x - end).dot(u) * u;  // in the disc's plane
    if (r.norm() > c.radius) r *= c.radius / r.norm();
    best = std::min(best, (x - (end + r)).norm());
  }
  return inside ? -best : best;
}
double reference(const Obstacle& o, const Vector3d& x) {
  if (auto* s = std::get_if<Sphere>(&o)) {
    const Vector3d v = x - s->center;
    const Vector3d nearest = s->center + s->radius * v.normalized();
    return v.norm() < s->radius ? -(x - nearest).norm() : (x - nearest).norm();
  }
  if (auto* b = std::get_if<Box>(&o)) return box_reference(*b, x);
  if (auto* c = std::get_if<Capsule>(&o)) return capsule_reference(*c, x);
  if (auto* y = std::get_if<Cylinder>(&o)) return cylinder_reference(*y, x);
  // the plane in extended precision: n . x - n . point over |n|
  const Plane& p = std::get<Plane>(o);
  long double dot = 0, nn = 0;
  for (int i = 0; i < 3; ++i) {
    dot += static_cast<long double>(p.normal[i]) * (static_cast<long double>(x[i]) - p.point[i]);
    nn += static_cast<long double>(p.normal[i]) * p.normal[i];
  }
  return static_cast<double>(dot / std::sqrt(nn));
}

// ---- samples: surface points (with their outward normal) and query points ---------------------------------------

struct SurfacePoint {
  Vector3d p, n;
  bool face_interior;  // at least 1e-3 from an edge or rim (the normal is the gradient on both sides)
};
SurfacePoint surface_point(const Obstacle& o, Rng& rng) {
  if (auto* s = std::get_if<Sphere>(&o)) {
    const Vector3d v = unit3(rng);
    return {s->center + s->radius * v, v, true};
  }
  if (auto* b = std::get_if<Box>(&o)) {
    const int k = static_cast<int>(rng() % 3);
    const double sign = rng() % 2 ? 1.0 : -1.0;
    Vector3d q;
    bool interior = true;
    for (int i = 0; i < 3; ++i) {
      q[i] = i == k ? sign * b->half_extents[i] : uniform(rng, -b->half_extents[i], b->half_extents[i]);
      if (i != k) interior = interior && std::abs(q[i]) < b->half_extents[i] - 1e-3;
    }
    return {b->center + b->rotation * q, sign * b->rotation.col(k), interior};
  }
  if (auto* c = std::get_if<Capsule>(&o)) {
    const Vector3d u = (c->b - c->a).normalized();
    const double pick = uniform(rng, 0.0, 1.0);
    if (pick < 0.6) {
      const Vector3d n = perp_unit(rng, u);
      return {c->a + uniform(rng, 0.0, 1.0) * (c->b - c->a) + c->radius * n, n, true};
    }
    Vector3d v = unit3(rng);
    const bool at_b = pick > 0.8;
    if ((v.dot(u) > 0) != at_b) v -= 2 * v.dot(u) * u;  // onto that end's hemisphere
    return {(at_b ? c->b : c->a) + c->radius * v, v, true};
  }
  if (auto* c = std::get_if<Cylinder>(&o)) {
    const Vector3d u = (c->b - c->a).normalized();
    const double len = (c->b - c->a).norm(), pick = uniform(rng, 0.0, 1.0);
    const Vector3d e = perp_unit(rng, u);
    if (pick < 0.5) {
      const double t = uniform(rng, 0.0, len);
      return {c->a + t * u + c->radius * e, e, t > 1e-3 && t < len - 1e-3};
    }
    const double rho = c->radius * std::sqrt(uniform(rng, 0.0, 1.0));
    const bool at_b = pick > 0.75;
    return {(at_b ? c->b : c->a) + rho * e, at_b ? u : Vector3d(-u), rho < c->radius - 1e-3};
  }
  const Plane& p = std::get<Plane>(o);
  const Vector3d n = p.normal.normalized();
  return {p.point + uniform(rng, -2, 2) * perp_unit(rng, n) + uniform(rng, -2, 2) * perp_unit(rng, n), n, true};
}

// Centre and size of the region the query points fill.
void extent(const Obstacle& o, Vector3d& centre, double& size) {
  if (auto* s = std::get_if<Sphere>(&o)) centre = s->center, size = s->radius;
  if (auto* b = std::get_if<Box>(&o)) centre = b->center, size = b->half_extents.norm();
  if (auto* c = std::get_if<Capsule>(&o)) centre = 0.5 * (c->a + c->b), size = 0.5 * (c->b - c->a).norm() + c->radius;
  if (auto* c = std::get_if<Cylinder>(&o)) centre = 0.5 * (c->a + c->b), size = 0.5 * (c->b - c->a).norm() + c->radius;
  if (auto* p = std::get_if<Plane>(&o)) centre = p->point, size = 1.0;
}

// False near the set where the distance is not differentiable: within 1e-4 of a crease (the interior ties), within
// 1e-2 of the centre or axis, where the curvature 1 / r makes the differences' error h^2 / r^2 too large.
bool smooth_at(const Obstacle& o, const Vector3d& x) {
  constexpr double kGap = 1e-4, kCurved = 1e-2;
  if (auto* s = std::get_if<Sphere>(&o)) return (x - s->center).norm() > kCurved;
  if (auto* b = std::get_if<Box>(&o)) {
    const Vector3d q = b->rotation.transpose() * (x - b->center);
    const Vector3d depth = b->half_extents - q.cwiseAbs();
    if (depth.minCoeff() < 0) return true;  // outside a convex set the distance is C1
    Vector3d sorted = depth;
    std::sort(sorted.data(), sorted.data() + 3);
    return sorted[1] - sorted[0] > kGap;
  }
  if (auto* c = std::get_if<Capsule>(&o)) return capsule_reference(*c, x) + c->radius > kCurved;
  if (auto* c = std::get_if<Cylinder>(&o)) {
    const Vector3d u = (c->b - c->a).normalized();
    const double len = (c->b - c->a).norm(), t = (x - c->a).dot(u);
    const double rho = (x - c->a - t * u).norm();
    const double w1 = rho - c->radius, w2 = std::abs(t - 0.5 * len) - 0.5 * len;
    if (w1 > 0 || w2 > 0) return true;
    return std::abs(w1 - w2) > kGap && rho > kCurved;
  }
  return true;
}

Vector3d central_difference(const Obstacle& o, const Vector3d& x, double h) {
  Vector3d g, fd;
  for (int i = 0; i < 3; ++i) {
    Vector3d xp = x, xm = x;
    xp[i] += h;
    xm[i] -= h;
    fd[i] = (liesvf::signed_distance(o, xp, g) - liesvf::signed_distance(o, xm, g)) / (2 * h);
  }
  return fd;
}

class Primitive : public ::testing::TestWithParam<int> {};

}  // namespace

// Random obstacles of the type, points inside, outside and within 1e-3 .. 1e-7 of the surface.
TEST_P(Primitive, DistanceMatchesAnIndependentComputationAndTheGradientItsDerivative) {
  Rng rng(1000 + GetParam());
  int inside = 0, outside = 0, fd_checked = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const Obstacle o = random_obstacle(rng, GetParam());
    Vector3d centre = Vector3d::Zero();
    double size = 1.0;
    extent(o, centre, size);
    std::vector<Vector3d> points;
    for (int i = 0; i < 200; ++i) points.push_back(centre + uniform3(rng, -2 * size, 2 * size));
    for (int i = 0; i < 100; ++i) {
      const SurfacePoint s = surface_point(o, rng);
      const double offsets[] = {1e-3, -1e-3, 1e-5, -1e-5, 1e-7, -1e-7};
      points.push_back(s.p + offsets[i % 6] * s.n);
    }
    for (const Vector3d& x : points) {
      SCOPED_TRACE(::testing::Message() << liesvf::obstacle_type_name(o) << " x = " << x.transpose());
      Vector3d g;
      const double d = liesvf::signed_distance(o, x, g);
      EXPECT_NEAR(d, reference(o, x), 1e-12);
      EXPECT_NEAR(g.norm(), 1.0, 1e-12);
      (d < 0 ? inside : outside)++;
      // 1e-3 from the surface: outside an edge the distance curves with radius |d| (error h^2 / |d|^2)
      if (std::abs(d) > 1e-3 && smooth_at(o, x)) {
        EXPECT_LT((central_difference(o, x, 1e-6) - g).norm(), 1e-6);
        ++fd_checked;
      }
    }
  }
  EXPECT_GT(inside, 500);
  EXPECT_GT(outside, 2000);
  EXPECT_GT(fd_checked, 2000);
}

// On the surface the distance is 0; just off a face (away from edges and rims) the gradient is its outward normal.
TEST_P(Primitive, SurfaceIsAtZeroAndItsNormalIsTheGradient) {
  Rng rng(2000 + GetParam());
  for (int trial = 0; trial < 20; ++trial) {
    const Obstacle o = random_obstacle(rng, GetParam());
    for (int i = 0; i < 200; ++i) {
      const SurfacePoint s = surface_point(o, rng);
      Vector3d g;
      EXPECT_NEAR(liesvf::signed_distance(o, s.p, g), 0.0, 1e-12);
      if (!s.face_interior) continue;
      for (double off : {1e-6, -1e-6}) {
        EXPECT_NEAR(liesvf::signed_distance(o, s.p + off * s.n, g), off, 1e-12);
        EXPECT_LT((g - s.n).norm(), 1e-9) << liesvf::obstacle_type_name(o) << " at " << s.p.transpose();
      }
    }
  }
}

std::string type_test_name(const ::testing::TestParamInfo<int>& info) {
  static const char* const kNames[] = {"Sphere", "Box", "Capsule", "Cylinder", "Plane"};
  return kNames[info.param];
}
INSTANTIATE_TEST_SUITE_P(AllTypes, Primitive, ::testing::Range(0, 5), type_test_name);

// The cylinder once more against a fine sampling of its surface (360 x 200 wall points, 100 x 360 per disc).
TEST(Cylinder, DistanceMatchesAFineSamplingOfTheSurface) {
  Rng rng(7);
  const Cylinder c{Vector3d(0.1, -0.2, 0.3), Vector3d(0.5, 0.4, 0.1), 0.25};
  const Vector3d u = (c.b - c.a).normalized();
  const Vector3d e1 = u.unitOrthogonal(), e2 = u.cross(e1);
  const double len = (c.b - c.a).norm();
  std::vector<Vector3d> samples;
  for (int i = 0; i < 360; ++i) {
    const double th = 2 * M_PI * i / 360;
    const Vector3d e = std::cos(th) * e1 + std::sin(th) * e2;
    for (int j = 0; j <= 200; ++j) samples.push_back(c.a + len * j / 200 * u + c.radius * e);
    for (int j = 0; j < 100; ++j) {
      samples.push_back(c.a + c.radius * j / 100 * e);
      samples.push_back(c.b + c.radius * j / 100 * e);
    }
  }
  // the largest gap between neighbouring samples bounds how far the sampled minimum can be above the true one
  const double spacing = std::max({2 * M_PI * c.radius / 360, len / 200, c.radius / 100});
  for (int k = 0; k < 60; ++k) {
    const Vector3d x = 0.5 * (c.a + c.b) + uniform3(rng, -0.6, 0.6);
    double sampled = kInf;
    for (const Vector3d& s : samples) sampled = std::min(sampled, (x - s).norm());
    Vector3d g;
    const double d = liesvf::signed_distance(c, x, g);
    EXPECT_LE(std::abs(d), sampled + 1e-12);
    EXPECT_LE(sampled, std::abs(d) + spacing);
  }
}

// The documented choices on the measure-zero sets: always a unit vector, deterministic.
TEST(MeasureZeroSets, GradientChoicesAreTheDocumentedUnitVectors) {
  Vector3d g;
  const Sphere s{Vector3d(1, 2, 3), 0.5};
  EXPECT_DOUBLE_EQ(liesvf::signed_distance(s, s.center, g), -0.5);
  EXPECT_EQ(g, Vector3d::UnitZ());
  const Eigen::Matrix3d R = liesvf::so3::exp(Vector3d(0.3, -0.2, 0.9));
  const Box cube{Vector3d(0.5, 0, 0), Vector3d(0.2, 0.2, 0.2), R};
  EXPECT_NEAR(liesvf::signed_distance(cube, cube.center, g), -0.2, 1e-15);  // all faces tie: the first axis, +
  EXPECT_LT((g - R.col(0)).norm(), 1e-15);
  const Box slab{Vector3d::Zero(), Vector3d(0.3, 0.1, 0.1), Eigen::Matrix3d::Identity()};
  EXPECT_DOUBLE_EQ(liesvf::signed_distance(slab, Vector3d(0.1, 0.05, -0.05), g), -0.05);  // y ties z: y
  EXPECT_EQ(g, Vector3d::UnitY());
  const Capsule cap{Vector3d(0, 0, 0), Vector3d(0, 0, 1), 0.1};
  EXPECT_DOUBLE_EQ(liesvf::signed_distance(cap, Vector3d(0, 0, 0.4), g), -0.1);
  EXPECT_NEAR(g.norm(), 1.0, 1e-15);
  EXPECT_NEAR(g.z(), 0.0, 1e-15);  // perpendicular to the axis
  // (binary fractions, so the ties below are exact)
  const Cylinder cyl{Vector3d(0, 0, 0), Vector3d(0, 0, 1), 0.25};
  EXPECT_DOUBLE_EQ(liesvf::signed_distance(cyl, Vector3d(0, 0, 0.5), g), -0.25);  // on the axis, the wall is nearer
  EXPECT_NEAR(g.norm(), 1.0, 1e-15);
  EXPECT_NEAR(g.z(), 0.0, 1e-15);
  EXPECT_DOUBLE_EQ(liesvf::signed_distance(cyl, Vector3d(0, 0, 0.125), g), -0.125);  // nearer the end at a: -axis
  EXPECT_EQ(g, Vector3d(0, 0, -1));
  EXPECT_DOUBLE_EQ(liesvf::signed_distance(cyl, Vector3d(0.125, 0, 0.875), g), -0.125);  // w1 = w2: the wall
  EXPECT_EQ(g, Vector3d::UnitX());
}

TEST(SceneQueries, DistanceIsTheMinimumOverObstaclesWithTheNearestGradient) {
  Rng rng(11);
  std::vector<Obstacle> obstacles;
  for (int i = 0; i < 10; ++i) obstacles.push_back(random_obstacle(rng, i % 4));  // no plane: a bounded scene
  const Scene scene(obstacles, 0.02);
  ASSERT_EQ(scene.size(), 10u);
  for (int k = 0; k < 2000; ++k) {
    const Vector3d x = uniform3(rng, -2, 2);
    double best = kInf;
    std::size_t arg = Scene::npos;
    Vector3d g_best, g;
    for (std::size_t i = 0; i < scene.size(); ++i) {
      const double d = scene.obstacle_distance(i, x, g);
      EXPECT_NEAR(d, reference(scene.obstacle(i), x), 1e-12);
      if (d < best) best = d, arg = i, g_best = g;
    }
    std::size_t nearest = 0;
    EXPECT_EQ(scene.distance(x, g, &nearest), best);
    EXPECT_EQ(nearest, arg);
    EXPECT_EQ(g, g_best);
    EXPECT_EQ(scene.distance(x), best);
  }
  // ties: the lowest index
  const Scene twins({Sphere{Vector3d::Zero(), 0.1}, Sphere{Vector3d::Zero(), 0.1}});
  Vector3d g;
  std::size_t nearest = 5;
  EXPECT_DOUBLE_EQ(twins.distance(Vector3d(1, 0, 0), g, &nearest), 0.9);
  EXPECT_EQ(nearest, 0u);
}

TEST(SceneQueries, EmptySceneNonFinitePointAndBadIndex) {
  const Scene empty;
  Vector3d g;
  std::size_t nearest = 0;
  EXPECT_EQ(empty.distance(Vector3d(1, 2, 3), g, &nearest), kInf);
  EXPECT_EQ(g, Vector3d::Zero());
  EXPECT_EQ(nearest, Scene::npos);
  EXPECT_EQ(empty.margin(), 0.0);
  const Scene one({Plane{Vector3d::Zero(), Vector3d(0, 0, 2)}});
  for (double bad : {std::nan(""), kInf, -kInf}) {
    EXPECT_TRUE(std::isnan(one.distance(Vector3d(0, bad, 0), g, &nearest)));
    EXPECT_TRUE(g.array().isNaN().all());
    EXPECT_EQ(nearest, Scene::npos);
    EXPECT_TRUE(std::isnan(one.obstacle_distance(0, Vector3d(bad, 0, 0), g)));
  }
  EXPECT_TRUE(std::isnan(one.obstacle_distance(1, Vector3d::Zero(), g)));
  EXPECT_THROW(one.obstacle(1), liesvf::ShapeError);
  EXPECT_EQ(std::get<Plane>(one.obstacle(0)).normal, Vector3d(0, 0, 1));  // stored unit
}

TEST(SceneReplace, SameTypeIsCheckedAllocationFreeAndAFailureChangesNothing) {
  Scene scene({Sphere{Vector3d::Zero(), 0.1}, Box{Vector3d(1, 0, 0), Vector3d(0.1, 0.1, 0.1), Eigen::Matrix3d::Identity()}});
  const Obstacle moved = Sphere{Vector3d(0, 0, 1), 0.2};
  const long allocations = liesvf_test::allocations_during([&] { scene.replace(0, moved); });
  if (liesvf_test::kMallocHooked) {
    EXPECT_EQ(allocations, 0);
  }
  EXPECT_DOUBLE_EQ(scene.distance(Vector3d(0, 0, 2)), 0.8);
  EXPECT_THROW(scene.replace(0, Box{}), liesvf::ModelError);                 // another type
  EXPECT_THROW(scene.replace(2, moved), liesvf::ShapeError);                 // no such obstacle
  EXPECT_THROW(scene.replace(0, Sphere{Vector3d::Zero(), -1.0}), liesvf::ModelError);
  try {
    scene.replace(1, Box{Vector3d::Zero(), Vector3d(0.1, -0.1, 0.1), Eigen::Matrix3d::Identity()});
    ADD_FAILURE();
  } catch (const liesvf::ModelError& e) {
    EXPECT_NE(std::string(e.what()).find("scene: obstacle 1 (box): half_extents must be > 0"), std::string::npos);
  }
  EXPECT_EQ(std::get<Sphere>(scene.obstacle(0)).radius, 0.2);  // unchanged by the failures
  EXPECT_EQ(std::get<Box>(scene.obstacle(1)).center, Vector3d(1, 0, 0));
}

// The 1 kHz path: no allocation; the time per query of a 10-obstacle scene printed (not asserted: a shared VM).
TEST(SceneQueries, AllocateNothingAndTimePerQuery) {
  Rng rng(3);
  std::vector<Obstacle> obstacles;
  for (int i = 0; i < 10; ++i) obstacles.push_back(random_obstacle(rng, i % 5));
  const Scene scene(obstacles, 0.02);
  std::vector<Vector3d> points;
  for (int i = 0; i < 1000; ++i) points.push_back(uniform3(rng, -2, 2));
  double sum = 0.0;
  Vector3d g, gsum = Vector3d::Zero();
  const long allocations = liesvf_test::allocations_during([&] {
    for (const Vector3d& x : points) {
      std::size_t nearest;
      sum += scene.distance(x, g, &nearest) + scene.distance(x);
      gsum += g;
      for (std::size_t i = 0; i < scene.size(); ++i) sum += scene.obstacle_distance(i, x, g);
    }
  });
  if (liesvf_test::kMallocHooked) {
    EXPECT_EQ(allocations, 0);
  }
  const int reps = 300;
  const auto t0 = std::chrono::steady_clock::now();
  for (int r = 0; r < reps; ++r) {
    for (const Vector3d& x : points) {
      sum += scene.distance(x, g);
      gsum += g;
    }
  }
  const double ns = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() /
                    (reps * static_cast<double>(points.size()));
  std::printf("[scene] distance + gradient, 10 obstacles (2 of each type): %.1f ns per query (checksum %.3g)\n", ns,
              sum + gsum.sum());
  EXPECT_TRUE(std::isfinite(sum));
}
