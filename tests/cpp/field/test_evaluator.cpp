// VectorField: fields built here (random spectrally normalised weights, written by the independent test writer)
// for all five manifolds. Properties from docs/conventions.md: F(0) = 0, the closed-form J_F against finite
// differences, the public velocity against d/dt chart(x(t)) along it, the latent decaying as y_dot = -kappa y,
// inverse_flow, the per-step singular-value bound, invariance under moving the goal, the batch evaluation, no
// allocation, and bad poses and targets -> their typed exception. (Bad files: test_loader.cpp; the task-space
// adapters: test_task_adapters.cpp; a closed loop: control/test_closed_loop.cpp.)
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <new>
#include <random>
#include <sstream>
#include <vector>

#include "liesvf/errors.hpp"
#include "liesvf/field/task_adapters.hpp"
#include "liesvf/field/vector_field.hpp"
#include "field_test_helpers.hpp"
#include "reference_linalg.hpp"
#include "safetensors_writer.hpp"
#include "alloc_counter.hpp"

using liesvf_test::g_allocations;
using liesvf_test::g_counting;
using liesvf::DomainError;
using liesvf::Group;
using liesvf::kGroups;  // every group, in the order of the enum
using liesvf::ShapeError;
using liesvf::VectorField;
using Vector = VectorField::Vector;
using Matrix = VectorField::Matrix;
using namespace liesvf_test;  // field_test_helpers.hpp

TEST(VectorField, FlowFixesTheOriginAndTheTarget) {
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    const VectorField f = field_for(g, 3);
    VectorField::Workspace ws(f);
    Matrix J;
    const Vector F0 = f.flow(ws, Vector::Zero(f.dim()), &J);
    for (int i = 0; i < f.dim(); ++i) EXPECT_EQ(F0(i), 0.0);  // exactly
    EXPECT_LT(f.velocity(ws, f.target()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT(f.latent(ws, f.target()).cwiseAbs().maxCoeff(), 1e-12);
    EXPECT_LT(f.potential(ws, f.target()), 1e-24);
  }
}

TEST(VectorField, FlowJacobianMatchesFiniteDifferences) {
  std::mt19937 gen(11);
  double worst = 0;
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    const VectorField f = field_for(g, 5);
    VectorField::Workspace ws(f);
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::MatrixXd x = random_pose(g, f.target(), bounds_of(f), gen);
      const Vector u = f.chart(x).cwiseQuotient(f.chart_scale());
      Matrix J;
      f.flow(ws, u, &J);
      EXPECT_LE(rel_err(f.flow_jacobian(ws, x), J), 1e-15);
      const double h = 1e-6;
      Eigen::MatrixXd fd(f.dim(), f.dim());
      for (int c = 0; c < f.dim(); ++c) {
        Vector up = u, um = u;
        up(c) += h;
        um(c) -= h;
        fd.col(c) = (f.flow(ws, up) - f.flow(ws, um)) / (2 * h);
      }
      worst = std::max(worst, rel_err(J, fd));
      EXPECT_LE(rel_err(J, fd), 1e-7);
      // The flow really is non-trivial here (the test would be vacuous at J = I).
      if (trial == 0) {
        EXPECT_GT((J - Matrix::Identity(f.dim(), f.dim())).norm(), 1e-3);
      }
    }
  }
  RecordProperty("worst_jacobian_fd_rel_err", num(worst));
}

TEST(VectorField, VelocityIsTheChartDerivative) {
  // d/dt chart(x(t)) along the public velocity must be z_dot = -kappa D J_F^-1 F(u): this checks the chart
  // differential (J_l, R_H, R_b dE) against group motion built independently here (AngleAxis, great circles).
  std::mt19937 gen(12);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    const VectorField f = field_for(g, 7);
    VectorField::Workspace ws(f);
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::MatrixXd x = random_pose(g, f.target(), bounds_of(f), gen);
      const Vector v = f.velocity(ws, x);
      const Vector z = f.chart(x);
      const Vector u = z.cwiseQuotient(f.chart_scale());
      Matrix J;
      const Vector F = f.flow(ws, u, &J);
      const Eigen::VectorXd zdot = -f.kappa() * f.chart_scale().cwiseProduct(J.partialPivLu().solve(F));
      EXPECT_LE(rel_err(f.chart_velocity(ws, z), zdot), 1e-14);
      const double h = 1e-6;
      const Eigen::VectorXd fd = (f.chart(move(g, x, v, h)) - f.chart(move(g, x, v, -h))) / (2 * h);
      EXPECT_LE(rel_err(fd, zdot), 1e-6) << "fd " << fd.transpose() << "\nzdot " << zdot.transpose();
      if (g == Group::S2) {
        EXPECT_LT(std::abs(v.dot(Eigen::Vector3d(x.col(0)))), 1e-14);  // tangent at x
      }
    }
  }
}

TEST(VectorField, LatentDecaysExponentiallyAlongTheField) {
  // y_dot = -kappa y and d/dt potential = -2 kappa potential, with goals far from the identity.
  std::mt19937 gen(13);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    const VectorField f = field_for(g, 9);
    VectorField::Workspace ws(f);
    ASSERT_GT((f.target() - Eigen::MatrixXd::Identity(f.pose_rows(), f.pose_cols())).norm(), 0.1);
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::MatrixXd x = random_pose(g, f.target(), bounds_of(f), gen);
      const Vector v = f.velocity(ws, x);
      const Vector y = f.latent(ws, x);
      const double h = 1e-6;
      const Eigen::VectorXd ydot = (f.latent(ws, move(g, x, v, h)) - f.latent(ws, move(g, x, v, -h))) / (2 * h);
      const Eigen::VectorXd want = -f.kappa() * y;
      EXPECT_LE((ydot - want).norm(), 1e-6 * want.norm()) << ydot.transpose() << " vs " << want.transpose();
      const double pdot = (f.potential(ws, move(g, x, v, h)) - f.potential(ws, move(g, x, v, -h))) / (2 * h);
      EXPECT_NEAR(pdot, -2 * f.kappa() * f.potential(ws, x), 1e-6 * f.potential(ws, x));
    }
  }
}

TEST(VectorField, LatentRatesAndSpeedLimit) {
  // Per-axis rates K and the speed limit v: y_dot = -sigma(y) K y, sigma = (1 + |K y|^2 / v^2)^-1/2, by central
  // differences along the field; the potential decreases; a field with all rates equal is the paper's field.
  std::mt19937 gen(21);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    const int d = tangent_dim(g);
    Spec spec;
    for (int i = 0; i < d; ++i) spec.rates.push_back(1.0 + 2.5 * i / std::max(1, d - 1));
    spec.latent_speed = 0.3;
    const VectorField f = field_for(g, 9, spec);
    VectorField::Workspace ws(f);
    ASSERT_EQ(f.latent_rates().size(), d);
    EXPECT_DOUBLE_EQ(f.kappa(), 1.3);  // the slowest rate
    EXPECT_EQ(f.latent_speed(), 0.3);
    double smallest_sigma = 1;
    for (int trial = 0; trial < 20; ++trial) {
      const Eigen::MatrixXd x = random_pose(g, f.target(), bounds_of(f), gen);
      const Vector v = f.velocity(ws, x);
      const Vector y = f.latent(ws, x);
      const Eigen::VectorXd ky = f.latent_rates().cwiseProduct(y);
      const double sigma = 1.0 / std::sqrt(1.0 + ky.squaredNorm() / (0.3 * 0.3));
      smallest_sigma = std::min(smallest_sigma, sigma);
      const double h = 1e-6;
      const Eigen::VectorXd ydot = (f.latent(ws, move(g, x, v, h)) - f.latent(ws, move(g, x, v, -h))) / (2 * h);
      const Eigen::VectorXd want = -sigma * ky;
      EXPECT_LE((ydot - want).norm(), 1e-6 * want.norm()) << ydot.transpose() << " vs " << want.transpose();
      EXPECT_LT(y.dot(ydot), 0.0);  // d/dt 1/2 |y|^2 < 0
    }
    EXPECT_LT(smallest_sigma, 0.5);  // the limit was active
    // rates all equal, no speed tensor: the same velocities as the [1] kappa file
    Spec equal;
    equal.rates.assign(d, 1.0);
    const VectorField a = field_for(g, 9, equal), b = field_for(g, 9);
    VectorField::Workspace wa(a), wb(b);
    EXPECT_TRUE(std::isinf(b.latent_speed()));
    const Eigen::MatrixXd x = random_pose(g, a.target(), bounds_of(a), gen);
    EXPECT_EQ(Eigen::VectorXd(a.velocity(wa, x)), Eigen::VectorXd(b.velocity(wb, x)));
  }
}

TEST(VectorField, InverseFlow) {
  std::mt19937 gen(14);
  double worst = 0;
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    Spec spec;
    spec.gamma = 0.9;  // the slowest contraction allowed
    spec.steps = 6;
    const VectorField f = field_for(g, 15, spec);
    VectorField::Workspace ws(f);
    for (int trial = 0; trial < 20; ++trial) {
      const Vector u = f.chart(random_pose(g, f.target(), bounds_of(f), gen)).cwiseQuotient(f.chart_scale());
      const Vector F = f.flow(ws, u);
      const Vector back = f.inverse_flow(ws, F);
      worst = std::max(worst, (back - u).cwiseAbs().maxCoeff());
      EXPECT_LE((back - u).cwiseAbs().maxCoeff(), 1e-10);
    }
  }
  RecordProperty("worst_inverse_flow_err", num(worst));
}

TEST(VectorField, StepJacobianSingularValuesAreCertified) {
  // One Euler step: J = I + dt grad h, with dt Lip(h) <= gamma, so its singular values lie in
  // [1 - gamma, 1 + gamma]; sampled over the whole domain, box corners and faces included.
  std::mt19937 gen(16);
  std::uniform_real_distribution<double> un(-1, 1);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    Spec spec;
    spec.steps = 1;
    spec.gamma = 0.9;
    spec.hidden = {16};
    double smin = 1, smax = 1;
    for (unsigned seed = 0; seed < 5; ++seed) {
      const VectorField f = field_for(g, 100 + seed, spec);
      VectorField::Workspace ws(f);
      for (int trial = 0; trial < 400; ++trial) {
        Vector u(f.dim());
        for (int i = 0; i < f.dim(); ++i) u(i) = un(gen);
        const int np = f.position_dim();
        for (int i = 0; i < np; ++i)
          if (trial % 3 == 0) u(i) = (un(gen) > 0 ? 1 : -1) * (1 - 0.05 * std::abs(un(gen)));  // near corners
        const double r = u.tail(f.dim() - np).norm();
        if (r > 0) u.tail(f.dim() - np) *= std::abs(un(gen)) / r;  // inside the ball
        Matrix J;
        f.flow(ws, u, &J);
        const Eigen::VectorXd sv = singular_values(Eigen::MatrixXd(J));
        smin = std::min(smin, sv.minCoeff());
        smax = std::max(smax, sv.maxCoeff());
      }
    }
    EXPECT_GE(smin, 1 - 0.9);
    EXPECT_LE(smax, 1 + 0.9);
    EXPECT_LT(smin, 0.99);  // not vacuous
  }
}

TEST(VectorField, OutsideTheBoxTheFlowIsTheIdentity) {
  std::mt19937 gen(17);
  for (Group g : {Group::SE2, Group::SE3}) {
    SCOPED_TRACE(liesvf::group_name(g));
    const VectorField f = field_for(g, 19);
    VectorField::Workspace ws(f);
    Eigen::MatrixXd x = random_pose(g, f.target(), bounds_of(f), gen);
    const int n = f.pose_rows() - 1;
    x.block(0, n, n, 1) += f.target().topLeftCorner(n, n).col(0) * 1.5 * f.chart_scale()(0);  // u_x > 1
    const Vector z = f.chart(x);
    ASSERT_GT(std::abs(z(0) / f.chart_scale()(0)), 1.0);
    EXPECT_LE(rel_err(f.latent(ws, x), z), 1e-15);
    EXPECT_LE(rel_err(f.flow_jacobian(ws, x), Matrix::Identity(f.dim(), f.dim())), 0.0);
    EXPECT_LE(rel_err(f.chart_velocity(ws, z), -f.kappa() * z), 1e-15);
  }
}

TEST(VectorField, CallerTargetEqualsAFieldStoredWithThatTarget) {
  std::mt19937 gen(18);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    Spec a;
    a.group = g;
    a.seed = 21;
    const VectorField fa = VectorField::from_bytes(make_field(a).bytes());
    Spec b = a;
    b.target = random_target(g, gen);
    const VectorField fb = VectorField::from_bytes(make_field(b).bytes());  // same weights, other goal
    VectorField::Workspace ws(fa);
    for (int trial = 0; trial < 5; ++trial) {
      const Eigen::MatrixXd x = random_pose(g, fb.target(), bounds_of(fb), gen);
      EXPECT_LE(rel_err(fa.velocity(ws, x, fb.target()), fb.velocity(ws, x)), 1e-14);
      EXPECT_LE(rel_err(fa.latent(ws, x, fb.target()), fb.latent(ws, x)), 1e-14);
      EXPECT_LE(rel_err(fa.velocity(ws, x, fa.target()), fa.velocity(ws, x)), 0.0);
      EXPECT_NEAR(fa.potential(ws, x, fb.target()), fb.potential(ws, x), 1e-14);
      EXPECT_LE(rel_err(fa.flow_jacobian(ws, x, fb.target()), fb.flow_jacobian(ws, x)), 1e-14);
    }
  }
}


TEST(VectorField, BadPosesAndTargets) {
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    const VectorField f = field_for(g, 25);
    VectorField::Workspace ws(f);
    const Eigen::MatrixXd T = f.target();
    EXPECT_THROW(f.velocity(ws, Eigen::MatrixXd::Identity(5, 5)), ShapeError);
    EXPECT_THROW(f.velocity(ws, Eigen::MatrixXd::Zero(f.pose_cols(), f.pose_rows() + 1)), ShapeError);
    Eigen::MatrixXd nan = T;
    nan(0, 0) = NAN;
    EXPECT_THROW(f.velocity(ws, nan), DomainError);
    EXPECT_THROW(f.latent(ws, nan), DomainError);
    EXPECT_THROW(f.chart(nan), DomainError);
    Eigen::MatrixXd inf = T;
    inf(1, 0) = INFINITY;
    EXPECT_THROW(f.potential(ws, inf), DomainError);
    Eigen::MatrixXd skewed = T;
    skewed(0, 0) += 1e-3;  // not orthonormal / not unit
    EXPECT_THROW(f.velocity(ws, skewed), DomainError);
    EXPECT_THROW(f.velocity(ws, T, skewed), DomainError);  // as a caller target
    EXPECT_THROW(f.flow_jacobian(ws, T, Eigen::MatrixXd::Identity(2, 7)), ShapeError);
    EXPECT_NO_THROW(f.velocity(ws, T + Eigen::MatrixXd::Constant(T.rows(), T.cols(), 1e-9)));  // tolerance 1e-6
    if (g == Group::SE2 || g == Group::SE3) {
      Eigen::MatrixXd row = T;
      row(f.pose_rows() - 1, 0) = 0.5;
      EXPECT_THROW(f.velocity(ws, row), DomainError);
    }
    if (g == Group::SO3 || g == Group::SE3) {
      Eigen::MatrixXd mirror = T;
      mirror.topLeftCorner<3, 3>() *= -1;  // orthogonal, det -1
      EXPECT_THROW(f.velocity(ws, mirror), DomainError);
    }
    EXPECT_THROW(f.flow(ws, Eigen::VectorXd::Zero(f.dim() + 1)), ShapeError);
    EXPECT_THROW(f.inverse_flow(ws, Eigen::VectorXd::Constant(f.dim(), NAN)), DomainError);
    // A workspace sized for other layers is refused, not overrun.
    Spec other;
    other.group = g;
    other.hidden = {3};
    const VectorField f2 = VectorField::from_bytes(make_field(other).bytes());
    VectorField::Workspace ws2(f2);
    EXPECT_THROW(f.velocity(ws2, T), ShapeError);
    Vector out;
    EXPECT_FALSE(f.try_velocity(ws2, T, T, out));
    EXPECT_FALSE(f.try_velocity(ws, nan, T, out));
    EXPECT_FALSE(f.try_velocity(ws, T, skewed, out));
    EXPECT_TRUE(f.try_velocity(ws, T, T, out));
  }
}

TEST(VectorField, EvaluationDoesNotAllocate) {
  if (!liesvf_test::kMallocHooked) GTEST_LOG_(INFO) << "no malloc hook on this platform: counting operator new only";
  std::mt19937 gen(31);
  for (Group g : kGroups)
  for (bool latent_options : {false, true}) {
    SCOPED_TRACE(liesvf::group_name(g));
    SCOPED_TRACE(latent_options ? "per-axis rates + speed limit" : "y_dot = -kappa y");
    Spec spec;
    spec.hidden = {200, 64};  // wide enough that a dynamic GEMM would use heap blocking buffers
    if (latent_options) {
      spec.rates.assign(tangent_dim(g), 2.0);
      spec.rates[0] = 1.0;
      spec.latent_speed = 0.5;
    }
    const VectorField f = field_for(g, 33, spec);
    VectorField::Workspace ws(f);
    const Eigen::MatrixXd x = random_pose(g, f.target(), bounds_of(f), gen);
    const Eigen::MatrixXd T2 = random_target(g, gen);
    const Vector z = f.chart(x);
    const Vector u = z.cwiseQuotient(f.chart_scale());
    double sink = 0;
    g_allocations = 0;
    g_counting = true;
    for (int i = 0; i < 3; ++i) {
      sink += f.velocity(ws, x).sum();
      sink += f.velocity(ws, x, T2).sum();
      sink += f.latent(ws, x).sum();
      sink += f.potential(ws, x, T2);
      sink += f.flow_jacobian(ws, x).sum();
      sink += f.chart_velocity(ws, z).sum();
      sink += f.inverse_flow(ws, u).sum();
      Vector out;
      sink += f.try_velocity(ws, x, T2, out) ? out.sum() : 0;
    }
    g_counting = false;
    EXPECT_EQ(g_allocations.load(), 0);
    EXPECT_TRUE(std::isfinite(sink));
  }
  // The adapter's real-time path.
  const VectorField f = field_for(Group::SE3, 35);
  liesvf::SE3FieldAdapter ad(f);
  const Eigen::Matrix4d T = f.target();
  const Eigen::Matrix4d x = random_pose(Group::SE3, T, bounds_of(f), gen);
  liesvf::Vector6d tw;
  g_allocations = 0;
  g_counting = true;
  const bool ok = ad.twist(x, T, tw);
  g_counting = false;
  EXPECT_TRUE(ok);
  EXPECT_EQ(g_allocations.load(), 0);
  // ... and the SE(2) adapter's.
  const VectorField f2 = field_for(Group::SE2, 37);
  liesvf::SE2FieldAdapter ad2(f2);
  const Eigen::Matrix4d T2 = ad2.default_target();
  Eigen::Matrix4d x2 = T2;
  x2(0, 3) += 0.1;
  x2(1, 3) -= 0.2;
  g_allocations = 0;
  g_counting = true;
  const bool ok2 = ad2.twist(x2, T2, tw);
  g_counting = false;
  EXPECT_TRUE(ok2);
  EXPECT_EQ(g_allocations.load(), 0);
  if (liesvf_test::kMallocHooked) {
    // The hook itself must see allocations (so that the zeros above mean something).
    g_allocations = 0;
    g_counting = true;
    Eigen::MatrixXd probe(50, 50);
    g_counting = false;
    probe.setZero();
    EXPECT_GT(g_allocations.load(), 0);
  }
}

