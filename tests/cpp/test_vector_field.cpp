// VectorField: fields built here (random spectrally normalised weights, written by the independent test writer)
// for all five manifolds. Properties from docs/conventions.md: F(0) = 0, the closed-form J_F against finite
// differences, the public velocity against d/dt chart(x(t)) along it, the latent decaying as y_dot = -kappa y,
// inverse_flow, the per-step singular-value bound, invariance under moving the goal, no allocation, and every
// kind of bad file / bad input -> its typed exception.
#include "liesvf/vector_field.hpp"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <atomic>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <algorithm>
#include <new>
#include <random>
#include <sstream>

#include "liesvf/controller.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/robot.hpp"
#include "liesvf/sim.hpp"
#include "field_test_helpers.hpp"
#include "safetensors_writer.hpp"

#include "alloc_counter.hpp"

using liesvf_test::g_allocations;
using liesvf_test::g_counting;
using liesvf::DomainError;
using liesvf::FormatError;
using liesvf::Group;
using liesvf::ModelError;
using liesvf::ShapeError;
using liesvf::VectorField;
using Vector = VectorField::Vector;
using Matrix = VectorField::Matrix;
using namespace liesvf_test;  // field_test_helpers.hpp

namespace {

const Group kGroups[] = {Group::SO2, Group::SO3, Group::SE2, Group::SE3, Group::S2};

}  // namespace

TEST(VectorField, LoadsEveryGroup) {
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    Spec spec;
    spec.group = g;
    spec.hidden = {5, 7, 6};
    spec.steps = 3;
    const FieldFile file = make_field(spec);
    const VectorField f = VectorField::from_bytes(file.bytes());
    EXPECT_EQ(f.group(), g);
    EXPECT_EQ(f.dim(), tangent_dim(g));
    EXPECT_EQ(f.velocity_dim(), g == Group::S2 ? 3 : tangent_dim(g));
    EXPECT_EQ(f.steps(), 3);
    EXPECT_EQ(f.hidden(), (std::vector<int>{5, 7, 6}));
    EXPECT_NEAR(f.gamma(), 0.8, 1e-15);
    EXPECT_EQ(f.kappa(), 1.3);
    const int rows = g == Group::SO2 ? 2 : g == Group::SE3 ? 4 : 3;
    EXPECT_EQ(f.pose_rows(), rows);
    EXPECT_EQ(f.pose_cols(), g == Group::S2 ? 1 : rows);
    std::vector<double> t = row_major(f.target());
    liesvf_test::RawTensor want = file.tensors.at("target");
    EXPECT_EQ(liesvf_test::le_bytes_f64(t), want.bytes);
  }
}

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
        const Eigen::VectorXd sv = Eigen::JacobiSVD<Eigen::MatrixXd>(Eigen::MatrixXd(J)).singularValues();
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

TEST(VectorField, BatchEvaluateMatchesSingleEvaluations) {
  std::mt19937 gen(19);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    const VectorField f = field_for(g, 23);
    VectorField::Workspace ws(f);
    const std::size_t B = 300;
    const int per = f.pose_rows() * f.pose_cols(), m = f.velocity_dim();
    std::vector<double> poses(B * per);
    std::vector<Eigen::MatrixXd> xs;
    for (std::size_t i = 0; i < B; ++i) {
      xs.push_back(random_pose(g, f.target(), bounds_of(f), gen, 1.2));
      const std::vector<double> rm = row_major(xs.back());
      std::copy(rm.begin(), rm.end(), poses.begin() + i * per);
    }
    for (int threads : {1, 3}) {
      std::vector<double> out(B * m, NAN);
      f.evaluate(poses.data(), B, out.data(), threads);
      const Eigen::MatrixXd T2 = random_target(g, gen);
      std::vector<double> out2(B * m, NAN);
      f.evaluate(poses.data(), B, out2.data(), T2, threads);
      for (std::size_t i = 0; i < B; i += 7) {
        const Vector v = f.velocity(ws, xs[i]), v2 = f.velocity(ws, xs[i], T2);
        for (int j = 0; j < m; ++j) {
          EXPECT_EQ(out[i * m + j], v(j));
          EXPECT_EQ(out2[i * m + j], v2(j));
        }
      }
    }
    // A bad pose is reported by index.
    std::vector<double> bad = poses;
    bad[200 * per] = NAN;
    std::vector<double> out(B * m);
    try {
      f.evaluate(bad.data(), B, out.data(), 3);
      ADD_FAILURE() << "no exception";
    } catch (const DomainError& e) {
      EXPECT_NE(std::string(e.what()).find("pose 200"), std::string::npos) << e.what();
    }
    EXPECT_THROW(f.evaluate(poses.data(), B, out.data(), Eigen::MatrixXd::Zero(f.pose_rows(), f.pose_cols())),
                 DomainError);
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

// ---------------------------------------------------------------------------------------------------------------
// bad files

namespace {
FieldFile good_file(Group g = Group::SE3) {
  Spec s;
  s.group = g;
  s.hidden = {4};
  s.steps = 2;
  return make_field(s);
}
}  // namespace

TEST(VectorFieldFile, EveryTruncationIsRejected) {
  const std::string full = good_file(Group::SO2).bytes();
  ASSERT_NO_THROW(VectorField::from_bytes(full));
  for (std::size_t n = 0; n < full.size(); ++n)
    EXPECT_THROW(VectorField::from_bytes(full.substr(0, n)), FormatError) << n;
}

TEST(VectorFieldFile, RandomBitFlipsGiveTypedErrors) {
  const BitFlips r = random_bit_flips(good_file(Group::SO3).bytes(), 3000, 41);
  EXPECT_GT(r.rejected, 1000);
  EXPECT_GT(r.loaded, 0);  // flips in the low mantissa bits of weights stay valid
}

TEST(VectorFieldFile, BadMetadata) {
  const FieldFile good = good_file();
  ASSERT_NO_THROW(VectorField::from_bytes(good.bytes()));
  for (const char* key : {"format", "format_version", "group", "steps", "dt", "activation", "hidden", "bounds",
                          "gamma", "lipschitz_alpha"}) {
    FieldFile f = good;
    f.meta.erase(key);
    expect_load_error<ModelError>(f, std::string("missing ") + key);
  }
  auto with = [&](const std::string& k, const std::string& v) {
    FieldFile f = good;
    f.meta[k] = v;
    return f;
  };
  expect_load_error<ModelError>(with("format", "other"), "format", "liesvf-field");
  expect_load_error<ModelError>(with("format_version", "4"), "newer version", "newer");
  expect_load_error<ModelError>(with("format_version", "0"), "version 0");
  expect_load_error<ModelError>(with("format_version", "1.0"), "version not an integer");
  expect_load_error<ModelError>(with("group", "SE4"), "group");
  expect_load_error<ModelError>(with("group", "SO3"), "group contradicts the shapes");
  expect_load_error<ModelError>(with("steps", "0"), "steps 0");
  expect_load_error<ModelError>(with("steps", "3"), "dt != 1/steps");
  expect_load_error<ModelError>(with("steps", "two"), "steps text");
  expect_load_error<ModelError>(with("dt", "0.25"), "dt");
  expect_load_error<ModelError>(with("dt", "nan"), "dt nan");
  expect_load_error<ModelError>(with("activation", "relu"), "activation");
  expect_load_error<ModelError>(with("hidden", "5"), "hidden vs shapes");
  expect_load_error<ModelError>(with("hidden", "4,4"), "hidden: more layers than tensors");
  expect_load_error<ModelError>(with("hidden", "-4"), "negative width");
  expect_load_error<ModelError>(with("bounds", "0.5,0.7"), "two bounds for SE3");
  expect_load_error<ModelError>(with("bounds", "0.5,0.7,1.9"), "bounds vs chart_scale");
  expect_load_error<ModelError>(with("bounds", "0.5,0.7,-0.9"), "negative bound");
  expect_load_error<ModelError>(with("lipschitz_alpha", "2"), "L_alpha of SO3 for SE3");
  expect_load_error<ModelError>(with("gamma", "0.5"), "gamma vs psi_scale");
  FieldFile so3 = good_file(Group::SO3);
  so3.meta["bounds"] = "1.0";
  expect_load_error<ModelError>(so3, "bounds for a rotation group");
}

TEST(VectorFieldFile, BadTensors) {
  const FieldFile good = good_file();
  auto set = [&](const std::string& name, liesvf_test::RawTensor t) { return with_tensor(good, name, std::move(t)); };
  auto drop = [&](const std::string& name) { return without_tensor(good, name); };
  for (const char* name : {"psi.0.weight", "psi.0.bias", "psi.1.weight", "psi.1.bias", "target", "chart_scale",
                           "psi_scale", "kappa"})
    expect_load_error<ModelError>(drop(name), std::string("missing tensor ") + name, name);
  expect_load_error<ModelError>(set("extra", liesvf_test::f64({1}, {0})), "extra tensor", "unexpected");

  // A NaN weight, an inf bias.
  {
    FieldFile f = good;
    std::string& b = f.tensors["psi.1.weight"].bytes;
    const std::string nan = liesvf_test::le_bytes_f64({NAN});
    b.replace(8, 8, nan);
    expect_load_error<ModelError>(f, "NaN weight", "NaN");
    FieldFile g = good;
    g.tensors["psi.0.bias"].bytes.replace(0, 8, liesvf_test::le_bytes_f64({INFINITY}));
    expect_load_error<ModelError>(g, "inf bias", "NaN or inf");
  }
  // Spectral norm 2: the certificate fails.
  {
    FieldFile f = good;
    liesvf_test::RawTensor& w = f.tensors["psi.1.weight"];
    std::vector<double> v(w.bytes.size() / 8);
    std::memcpy(v.data(), w.bytes.data(), w.bytes.size());
    for (double& x : v) x *= 2;
    w.bytes = liesvf_test::le_bytes_f64(v);
    expect_load_error<ModelError>(f, "spectral norm 2", "sigma_max");
    for (double& x : v) x *= 0.5 * (1 + 1e-7);  // just over the tolerance
    w.bytes = liesvf_test::le_bytes_f64(v);
    expect_load_error<ModelError>(f, "spectral norm 1 + 1e-7", "sigma_max");
  }
  // psi_scale too large for the certificate (metadata gamma made consistent with it).
  {
    FieldFile f = good;
    const double dt = 0.5, L = 6.0;
    f.tensors["psi_scale"] = liesvf_test::f64({1}, {0.95 / (dt * L)});
    f.meta["gamma"] = num(0.95);
    expect_load_error<ModelError>(f, "gamma 0.95", "certificate");
    f.tensors["psi_scale"] = liesvf_test::f64({1}, {0.9 / (dt * L)});
    f.meta["gamma"] = num(0.9);
    EXPECT_NO_THROW(VectorField::from_bytes(f.bytes()));  // gamma_max itself is allowed
  }
  expect_load_error<ModelError>(set("psi_scale", liesvf_test::f64({1}, {0})), "psi_scale 0");
  expect_load_error<ModelError>(set("psi_scale", liesvf_test::f64({1}, {-0.1})), "psi_scale < 0");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({1}, {0})), "kappa 0");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({1}, {-1})), "kappa < 0");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({}, {1})), "kappa scalar shape");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({2}, {1, 1})), "kappa two values");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({6}, {1, 1, 1, 1, 1, 0})), "a zero latent rate",
                                "kappa");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({6}, {1, 1, NAN, 1, 1, 1})), "a NaN latent rate");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({7}, std::vector<double>(7, 1.0))), "kappa [7]");
  EXPECT_NO_THROW(VectorField::from_bytes(set("kappa", liesvf_test::f64({6}, {1, 2, 3, 1, 1, 1})).bytes()));
  for (double v : {0.0, -1.0, double(NAN), double(INFINITY)})
    expect_load_error<ModelError>(set("latent_speed", liesvf_test::f64({1}, {v})), "bad latent_speed",
                                  "latent_speed");
  expect_load_error<ModelError>(set("latent_speed", liesvf_test::f64({2}, {1, 1})), "latent_speed shape");
  EXPECT_NO_THROW(VectorField::from_bytes(set("latent_speed", liesvf_test::f64({1}, {0.5})).bytes()));
  expect_load_error<ModelError>(set("psi.0.bias", liesvf_test::f64({3}, {0, 0, 0})), "bias shape");
  expect_load_error<ModelError>(set("psi.0.weight", liesvf_test::f64({4, 5}, std::vector<double>(20, 0.01))),
                                "weight in-dim");
  expect_load_error<ModelError>(set("psi.0.weight", liesvf_test::f64({24}, std::vector<double>(24, 0.01))),
                                "weight flattened");
  expect_load_error<ModelError>(set("chart_scale", liesvf_test::f64({6}, {0.5, 0.7, 0.9, kPi, kPi, 3.0})),
                                "chart_scale not pi", "chart_scale");
  expect_load_error<ModelError>(set("chart_scale", liesvf_test::f64({5}, {0.5, 0.7, 0.9, kPi, kPi})),
                                "chart_scale size");
  {
    FieldFile f = good;
    f.tensors["kappa"] = liesvf_test::RawTensor{"F32", {1}, liesvf_test::le_bytes_f32({1.0f})};
    expect_load_error<ModelError>(f, "F32 tensor", "F64");
    f.tensors["kappa"] = liesvf_test::RawTensor{"I64", {1}, std::string(8, '\0')};
    expect_load_error<FormatError>(f, "integer tensor");
  }
  // Targets that are not poses.
  {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T(0, 0) = 1.001;
    expect_load_error<ModelError>(set("target", liesvf_test::f64({4, 4}, row_major(T))), "non-orthonormal target",
                                  "target");
    T = Eigen::Matrix4d::Identity();
    T(3, 3) = 2;
    expect_load_error<ModelError>(set("target", liesvf_test::f64({4, 4}, row_major(T))), "bad bottom row");
    T = Eigen::Matrix4d::Identity();
    T(1, 1) = T(2, 2) = -1;
    T(0, 0) = -1;  // det -1
    expect_load_error<ModelError>(set("target", liesvf_test::f64({4, 4}, row_major(T))), "reflection");
    expect_load_error<ModelError>(set("target", liesvf_test::f64({3, 3}, row_major(Eigen::Matrix3d::Identity()))),
                                  "target shape");
    FieldFile s2 = good_file(Group::S2);
    s2.tensors["target"] = liesvf_test::f64({3}, {0, 0, 1.1});
    expect_load_error<ModelError>(s2, "non-unit S2 target");
    s2.tensors["target"] = liesvf_test::f64({3, 1}, {0, 0, 1});
    expect_load_error<ModelError>(s2, "S2 target as a column");
  }
}

TEST(VectorFieldFile, MissingFileIsIoError) {
  EXPECT_THROW(VectorField::load("/nonexistent/field.safetensors"), liesvf::IoError);
  EXPECT_THROW(VectorField::load(std::string(LIESVF_TEST_DATA_DIR) + "/fields/tiny.safetensors"), ModelError);
}

TEST(VectorFieldFile, ReadsTheTorchExporter) {
  // Written by liesvf.models.StableVectorField.export (tests/data/fields/make_fixtures.py), with extra metadata
  // keys (config, gamma_max) the reader must tolerate.
  const VectorField f = VectorField::load(std::string(LIESVF_TEST_DATA_DIR) + "/fields/exported_se3.safetensors");
  EXPECT_EQ(f.group(), Group::SE3);
  EXPECT_EQ(f.steps(), 5);
  EXPECT_EQ(f.hidden(), (std::vector<int>{8, 8}));
  Eigen::Matrix4d H = Eigen::Matrix4d::Identity();
  H.topLeftCorner<3, 3>() << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  H.block<3, 1>(0, 3) << 0.4, -0.2, 0.3;
  EXPECT_EQ(Eigen::MatrixXd(H), f.target());
  const double want_scale[] = {0.5, 0.6, 0.7, kPi, kPi, kPi};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(f.chart_scale()(i), want_scale[i]);
  EXPECT_NEAR(f.gamma(), 0.9 / (1 + std::exp(-1.5)), 1e-15);
  EXPECT_NEAR(f.kappa(), std::exp(0.2), 1e-15);
  VectorField::Workspace ws(f);
  EXPECT_EQ(f.flow(ws, Vector::Zero(6)), Vector::Zero(6));
  std::mt19937 gen(43);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::MatrixXd x = random_pose(Group::SE3, f.target(), bounds_of(f), gen);
    const Vector v = f.velocity(ws, x);
    const double h = 1e-6;
    const Eigen::VectorXd ydot =
        (f.latent(ws, move(Group::SE3, x, v, h)) - f.latent(ws, move(Group::SE3, x, v, -h))) / (2 * h);
    const Eigen::VectorXd want = -f.kappa() * f.latent(ws, x);
    EXPECT_LE((ydot - want).norm(), 1e-6 * want.norm());
  }
}
