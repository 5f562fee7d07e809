// VectorField::rollout (liesvf/field/rollout.hpp) for Euler and spline fields on all five manifolds: the path is
// the test's own loop of velocity() and exact group motion (field_test_helpers' move), step for step; arrival
// times and the stop; sub-steps; the same numbers on any number of threads; the kept path; bad options and
// starts -> DomainError; no allocation per step (the count does not grow with the steps).
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "alloc_counter.hpp"
#include "field_test_helpers.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/vector_field.hpp"
#include "spline_test_helpers.hpp"

using liesvf::DomainError;
using liesvf::Group;
using liesvf::kGroups;
using liesvf::RolloutOptions;
using liesvf::RolloutResult;
using liesvf::VectorField;
using namespace liesvf_test;

namespace {

std::vector<VectorField> fields_of(Group g) { return {field_for(g, 3), spline_field(g, 3)}; }

// `n` starts inside the field's domain, row-major one after the other.
std::vector<double> starts(const VectorField& f, int n, unsigned seed) {
  std::mt19937 gen(seed);
  std::vector<double> out;
  for (int i = 0; i < n; ++i) {
    const std::vector<double> p = row_major(random_pose(f.group(), f.target(), bounds_of(f), gen));
    out.insert(out.end(), p.begin(), p.end());
  }
  return out;
}

Eigen::MatrixXd pose_at(const VectorField& f, const double* p) {
  Eigen::MatrixXd x(f.pose_rows(), f.pose_cols());
  for (int r = 0; r < f.pose_rows(); ++r)
    for (int c = 0; c < f.pose_cols(); ++c) x(r, c) = p[r * f.pose_cols() + c];
  return x;
}

// Position (m) and rotation / geodesic (rad) distance to the target, from the definitions (matrix log angle via
// acos of the trace, away from the tolerance's edge).
std::pair<double, double> distance(const VectorField& f, const Eigen::MatrixXd& x) {
  const Eigen::MatrixXd& T = f.target();
  if (f.group() == Group::S2) return {0.0, std::acos(std::clamp(x.col(0).dot(T.col(0)), -1.0, 1.0))};
  const int n = f.group() == Group::SO2 || f.group() == Group::SE2 ? 2 : 3;
  const Eigen::MatrixXd R = T.topLeftCorner(n, n).transpose() * x.topLeftCorner(n, n);
  const double c = n == 2 ? R(0, 0) : 0.5 * (R.trace() - 1.0);
  const double rot = std::acos(std::clamp(c, -1.0, 1.0));
  const bool rigid = f.group() == Group::SE2 || f.group() == Group::SE3;
  return {rigid ? (x.block(0, n, n, 1) - T.block(0, n, n, 1)).norm() : 0.0, rot};
}

}  // namespace

TEST(Rollout, PathIsTheStepByStepLoop) {
  for (Group g : kGroups) {
    for (const VectorField& f : fields_of(g)) {
      const int n = 5;
      const std::vector<double> x0 = starts(f, n, 11);
      RolloutOptions o;
      o.dt = 0.02;
      o.steps = 60;
      o.keep_every = 1;
      const RolloutResult r = f.rollout(x0.data(), n, o);
      ASSERT_EQ(r.kept, 61u);
      const std::size_t per = static_cast<std::size_t>(f.pose_rows()) * f.pose_cols();
      VectorField::Workspace ws(f);
      for (int s = 0; s < n; ++s) {
        Eigen::MatrixXd x = pose_at(f, x0.data() + s * per);
        double speed = 0;
        for (long k = 0; k <= o.steps; ++k) {
          const Eigen::MatrixXd got = pose_at(f, r.path.data() + (k * n + s) * per);
          EXPECT_LE(rel_err(got, x), 1e-12) << liesvf::group_name(g) << " start " << s << " step " << k;
          if (k == o.steps) break;
          const VectorField::Vector v = f.velocity(ws, x);
          speed = std::max(speed, v.norm());
          x = move(g, x, v, o.dt);
        }
        EXPECT_LE(rel_err(pose_at(f, r.final_poses.data() + s * per), x), 1e-12);
        EXPECT_NEAR(r.max_speed[s], speed, 1e-12 * std::max(1.0, speed));
        EXPECT_EQ(r.steps_taken[s], o.steps);
        EXPECT_EQ(r.non_finite[s], 0);
        EXPECT_TRUE(std::isinf(r.arrival_time[s]));  // tolerance 0: not checked
      }
    }
  }
}

TEST(Rollout, StopsWhereItFirstArrives) {
  for (Group g : kGroups) {
    for (const VectorField& f : fields_of(g)) {
      const int n = 8;
      const std::vector<double> x0 = starts(f, n, 12);
      RolloutOptions free;
      free.dt = 0.05;
      free.steps = 400;
      free.keep_every = 1;
      RolloutOptions stop = free;
      stop.tolerance = 0.05;
      const RolloutResult a = f.rollout(x0.data(), n, free), b = f.rollout(x0.data(), n, stop);
      const std::size_t per = static_cast<std::size_t>(f.pose_rows()) * f.pose_cols();
      for (int s = 0; s < n; ++s) {
        long first = -1;  // the first kept state of the free path within the tolerance
        for (long k = 0; k <= free.steps && first < 0; ++k) {
          const auto [p, q] = distance(f, pose_at(f, a.path.data() + (k * n + s) * per));
          if (p < stop.tolerance && q < stop.tolerance) first = k;
        }
        ASSERT_GE(first, 0) << liesvf::group_name(g) << ": a start did not arrive in 20 s";
        EXPECT_DOUBLE_EQ(b.arrival_time[s], first * free.dt);
        EXPECT_EQ(b.steps_taken[s], first);
        for (long k = first; k <= free.steps; ++k)  // it stays where it arrived
          EXPECT_EQ(pose_at(f, b.path.data() + (k * n + s) * per), pose_at(f, a.path.data() + (first * n + s) * per));
        EXPECT_EQ(pose_at(f, b.final_poses.data() + s * per), pose_at(f, a.path.data() + (first * n + s) * per));
      }
      stop.stop_on_arrival = false;  // the arrival time without the stop, and the free path
      const RolloutResult c = f.rollout(x0.data(), n, stop);
      EXPECT_EQ(c.arrival_time, b.arrival_time);
      EXPECT_EQ(c.final_poses, a.final_poses);
    }
  }
}

TEST(Rollout, SubStepsAreShortStepsOfTheSameLoop) {
  for (Group g : kGroups) {
    const VectorField f = spline_field(g, 4);
    const std::vector<double> x0 = starts(f, 3, 13);
    RolloutOptions o;
    o.dt = 0.1;
    o.steps = 10;
    o.max_step = 0.02;
    const RolloutResult r = f.rollout(x0.data(), 3, o);
    const std::size_t per = static_cast<std::size_t>(f.pose_rows()) * f.pose_cols();
    VectorField::Workspace ws(f);
    for (int s = 0; s < 3; ++s) {
      Eigen::MatrixXd x = pose_at(f, x0.data() + s * per);
      for (long k = 0; k < o.steps; ++k) {
        double left = o.dt;
        while (left > 1e-12 * o.dt) {
          const VectorField::Vector v = f.velocity(ws, x);
          const double h = std::min(left, o.max_step / std::max(v.norm(), 1e-300));
          x = move(g, x, v, h);
          left -= h;
        }
      }
      EXPECT_LE(rel_err(pose_at(f, r.final_poses.data() + s * per), x), 1e-12) << liesvf::group_name(g);
    }
  }
}

TEST(Rollout, ThreadsGiveTheSameNumbers) {
  for (Group g : kGroups) {
    const VectorField f = spline_field(g, 5);
    const int n = 70;  // not a multiple of the threads' blocks
    const std::vector<double> x0 = starts(f, n, 14);
    RolloutOptions o;
    o.steps = 50;
    o.tolerance = 0.1;
    o.keep_every = 7;
    o.threads = 1;
    const RolloutResult one = f.rollout(x0.data(), n, o);
    o.threads = 3;
    const RolloutResult three = f.rollout(x0.data(), n, o);
    EXPECT_EQ(one.final_poses, three.final_poses);
    EXPECT_EQ(one.arrival_time, three.arrival_time);
    EXPECT_EQ(one.max_speed, three.max_speed);
    EXPECT_EQ(one.path, three.path);
    EXPECT_EQ(one.kept, 1u + 50 / 7);
  }
}

TEST(Rollout, TowardsACallerTarget) {
  std::mt19937 gen(15);
  for (Group g : kGroups) {
    const VectorField f = field_for(g, 6);
    const Eigen::MatrixXd goal = random_target(g, gen);
    const std::vector<double> x0 = starts(f, 4, 16);
    RolloutOptions o;
    o.steps = 30;
    const RolloutResult r = f.rollout(x0.data(), 4, o, goal);
    const std::size_t per = static_cast<std::size_t>(f.pose_rows()) * f.pose_cols();
    VectorField::Workspace ws(f);
    for (int s = 0; s < 4; ++s) {
      Eigen::MatrixXd x = pose_at(f, x0.data() + s * per);
      for (long k = 0; k < o.steps; ++k) x = move(g, x, f.velocity(ws, x, goal), o.dt);
      EXPECT_LE(rel_err(pose_at(f, r.final_poses.data() + s * per), x), 1e-12);
    }
  }
}

TEST(Rollout, BadOptionsAndStartsAreDomainErrors) {
  const VectorField f = field_for(Group::SE3, 7);
  std::vector<double> x0 = starts(f, 2, 17);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  auto bad = [&](auto change) {
    RolloutOptions o;
    o.steps = 3;
    change(o);
    EXPECT_THROW(f.rollout(x0.data(), 2, o), DomainError);
  };
  bad([](RolloutOptions& o) { o.dt = 0; });
  bad([&](RolloutOptions& o) { o.dt = nan; });
  bad([](RolloutOptions& o) { o.steps = -1; });
  bad([](RolloutOptions& o) { o.tolerance = -1; });
  bad([&](RolloutOptions& o) { o.tolerance = nan; });
  bad([](RolloutOptions& o) { o.max_step = -0.1; });
  bad([](RolloutOptions& o) { o.max_substeps = 0; });
  bad([](RolloutOptions& o) { o.keep_every = -2; });
  x0[16 + 3] = nan;  // the second start's position
  try {
    f.rollout(x0.data(), 2, RolloutOptions());
    ADD_FAILURE() << "a NaN start was accepted";
  } catch (const DomainError& e) {
    EXPECT_NE(std::string(e.what()).find("start 1"), std::string::npos) << e.what();
  }
  x0[16 + 3] = 0.1;
  x0[0] = 2.0;  // not a rotation
  EXPECT_THROW(f.rollout(x0.data(), 2, RolloutOptions()), DomainError);
  EXPECT_EQ(f.rollout(nullptr, 0, RolloutOptions()).batch, 0u);
}

TEST(Rollout, StepsDoNotAllocate) {
  if (!liesvf_test::kMallocHooked) GTEST_LOG_(INFO) << "no malloc hook on this platform: counting operator new only";
  for (Group g : kGroups) {
    for (const VectorField& f : fields_of(g)) {
      const std::vector<double> x0 = starts(f, 4, 18);
      auto count = [&](long steps) {
        RolloutOptions o;
        o.steps = steps;
        o.tolerance = 1e-9;  // never reached: every step is taken
        o.max_step = 0.01;
        o.threads = 1;
        return liesvf_test::allocations_during([&] { (void)f.rollout(x0.data(), 4, o); });
      };
      EXPECT_EQ(count(2), count(200)) << liesvf::group_name(g) << ": allocations grow with the steps";
    }
  }
}
