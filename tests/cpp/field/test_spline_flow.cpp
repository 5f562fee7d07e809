// Over 500 lines: every property below runs on files from one generator of spline parameters and its independent
// certificate (written here, not in the library); a split would have to move that generator into a shared header.
// The spline coupling flow (docs/conventions.md "The spline coupling flow", cpp/src/field/spline_flow.cpp): spline files
// written here from random parameters (conditioner weights divided by their exact spectral norm, random biases; the
// certificate metadata computed independently below) for all five manifolds. Properties: J_F against central
// differences, the velocity against the latent dynamics d/dt (y - y*) = -sigma K (y - y*), the exact inverse, the
// identity with J = I on the boundary and outside, a bijection of the domain whatever the parameters, the target as
// the exact equilibrium, a decreasing potential along the field, J_F's singular values within the certificate, no
// allocation, and every kind of bad spline file -> ModelError.
// Over 500 lines: every test here needs the spline-file writer and the independent certificate below.
#include <gtest/gtest.h>

#include <Eigen/LU>
#include <Eigen/SVD>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "alloc_counter.hpp"
#include "field_test_helpers.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/vector_field.hpp"
#include "reference_linalg.hpp"
#include "safetensors_writer.hpp"
#include "spline_test_helpers.hpp"

using liesvf::ConditioningBounds;
using liesvf::FlowType;
using liesvf::Group;
using liesvf::kGroups;  // every group, in the order of the enum
using liesvf::ModelError;
using liesvf::ShapeError;
using liesvf::VectorField;
using Vector = VectorField::Vector;
using Matrix = VectorField::Matrix;
using namespace liesvf_test;  // field_test_helpers.hpp

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// A point of the normalised domain, uniform in the box |u_p,i| < frac times the ball |u_r| < frac.
Vector random_u(const VectorField& f, std::mt19937& gen, double frac = 0.999) {
  std::uniform_real_distribution<double> unit(0, 1);
  std::normal_distribution<double> n;
  const int d = f.dim(), np = f.position_dim();
  Vector u(d);
  for (int i = 0; i < np; ++i) u(i) = frac * (2 * unit(gen) - 1);
  if (d > np) {
    for (int i = np; i < d; ++i) u(i) = n(gen);
    u.tail(d - np) *= frac * std::pow(unit(gen), 1.0 / (d - np)) / u.tail(d - np).norm();
  }
  return u;
}

bool in_domain(const VectorField& f, const Vector& u) {
  const int np = f.position_dim();
  for (int i = 0; i < np; ++i)
    if (!(std::abs(u(i)) < 1)) return false;
  return u.tail(f.dim() - np).squaredNorm() < 1;
}

Eigen::MatrixXd random_pose_of(const VectorField& f, std::mt19937& gen, double frac) {
  return random_pose(f.group(), f.target(), bounds_of(f), gen, frac);
}

double max_abs(const Eigen::MatrixXd& a) { return a.size() ? a.cwiseAbs().maxCoeff() : 0.0; }

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// loading and the public description

TEST(SplineFlow, LoadsEveryGroupWithItsDescription) {
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    SplineSpec spec;
    spec.group = g;
    spec.bins = 11;
    spec.hidden = {5, 7, 6};
    const VectorField f = VectorField::from_bytes(make_spline_field(spec).bytes());
    const int d = tangent_dim(g);
    EXPECT_EQ(f.flow_type(), FlowType::Spline);
    EXPECT_EQ(f.flow_layers(), 2 * d);
    EXPECT_EQ(f.spline_bins(), 11);
    EXPECT_EQ(f.hidden(), d == 1 ? std::vector<int>{} : (std::vector<int>{5, 7, 6}));
    EXPECT_EQ(f.steps(), 0);
    EXPECT_EQ(f.dt(), 0.0);
    EXPECT_EQ(f.psi_scale(), 0.0);
    EXPECT_EQ(f.gamma(), 0.0);
    EXPECT_EQ(f.kappa(), 1.3);
    const ConditioningBounds want = certificate(d, position_dim(g), 2 * d, 0.8, 3.0);
    const ConditioningBounds& c = f.conditioning();
    const double got[] = {c.slope_min, c.slope_max, c.det_min, c.det_max, c.sigma_min, c.sigma_max};
    const double expected[] = {want.slope_min, want.slope_max, want.det_min, want.det_max, want.sigma_min,
                               want.sigma_max};
    for (int k = 0; k < 6; ++k) EXPECT_NEAR(got[k], expected[k], 1e-13 * expected[k]) << k;
    EXPECT_NEAR(c.slope_max, std::exp(1.6), 1e-15);
    EXPECT_LT(c.sigma_min, c.slope_min);
    EXPECT_GT(c.sigma_max, c.slope_max);
  }
  // E = 0: the identity, every bound exactly 1.
  SplineSpec id;
  id.group = Group::SE3;
  id.log_slope = 0;
  const VectorField f = VectorField::from_bytes(make_spline_field(id).bytes());
  const ConditioningBounds& c = f.conditioning();
  for (double b : {c.slope_min, c.slope_max, c.det_min, c.det_max, c.sigma_min, c.sigma_max}) EXPECT_EQ(b, 1.0);
  VectorField::Workspace ws(f);
  std::mt19937 gen(1);
  const Vector u = random_u(f, gen);
  Matrix J;
  EXPECT_EQ(max_abs(f.flow(ws, u, &J) - u), 0.0);
  EXPECT_EQ(max_abs(J - Matrix::Identity(6, 6)), 0.0);
}

TEST(SplineFlow, EulerFilesDescribeTheirStepsAndMaySayFormatVersion2) {
  Spec spec;
  spec.group = Group::SE3;
  spec.steps = 3;
  spec.gamma = 0.6;
  FieldFile file = make_field(spec);
  const VectorField f = VectorField::from_bytes(file.bytes());
  EXPECT_EQ(f.flow_type(), FlowType::Euler);
  EXPECT_EQ(f.flow_layers(), 3);
  EXPECT_EQ(f.spline_bins(), 0);
  const ConditioningBounds& c = f.conditioning();
  EXPECT_NEAR(c.slope_min, 0.4, 1e-15);
  EXPECT_NEAR(c.slope_max, 1.6, 1e-15);
  EXPECT_NEAR(c.sigma_min, std::pow(0.4, 3), 1e-15);
  EXPECT_NEAR(c.sigma_max, std::pow(1.6, 3), 1e-14);
  EXPECT_NEAR(c.det_min, std::pow(0.4, 18), 1e-20);
  EXPECT_NEAR(c.det_max, std::pow(1.6, 18), 1e-9);
  // the same file as format_version 2 (and flow = euler) evaluates identically
  file.meta["format_version"] = "2";
  file.meta["flow"] = "euler";
  const VectorField f2 = VectorField::from_bytes(file.bytes());
  EXPECT_EQ(f2.flow_type(), FlowType::Euler);
  VectorField::Workspace ws(f), ws2(f2);
  std::mt19937 gen(2);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::MatrixXd x = random_pose_of(f, gen, 0.9);
    EXPECT_EQ(f.velocity(ws, x), f2.velocity(ws2, x));
  }
}

// ---------------------------------------------------------------------------------------------------------------
// the flow

TEST(SplineFlow, JacobianMatchesCentralDifferences) {
  std::mt19937 gen(11);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    SplineSpec spec;
    spec.bias_scale = 2.0;
    const VectorField f = spline_field(g, 5, spec);
    VectorField::Workspace ws(f);
    double worst = 0;
    for (int trial = 0; trial < 60; ++trial) {
      const Vector u = 0.95 * random_u(f, gen);
      Matrix J;
      f.flow(ws, u, &J);
      const double h = 1e-6;
      Eigen::MatrixXd fd(f.dim(), f.dim());
      for (int c = 0; c < f.dim(); ++c) {
        Vector up = u, um = u;
        up(c) += h;
        um(c) -= h;
        fd.col(c) = (f.flow(ws, up) - f.flow(ws, um)) / (2 * h);
      }
      worst = std::max(worst, rel_err(J, fd));
    }
    EXPECT_LT(worst, 1e-6);
    // flow_jacobian on a pose is J_F at its normalised chart coordinates
    const Eigen::MatrixXd x = random_pose_of(f, gen, 0.8);
    Matrix J;
    f.flow(ws, f.chart(x).cwiseQuotient(f.chart_scale()), &J);
    EXPECT_EQ(f.flow_jacobian(ws, x), J);
  }
}

TEST(SplineFlow, VelocityMovesTheLatentAlongMinusKDisplacement) {
  // d/dt (y - y*) along the field, by central differences on the group, is -sigma K (y - y*): this checks the
  // velocity (J_F^-1 and the chart differential) against the latent (F alone).
  std::mt19937 gen(13);
  for (Group g : kGroups)
    for (bool options : {false, true}) {
      SCOPED_TRACE(liesvf::group_name(g));
      SCOPED_TRACE(options ? "per-axis rates + speed limit" : "y_dot = -kappa (y - y*)");
      SplineSpec spec;
      spec.bias_scale = 2.0;
      if (options) {
        spec.rates.assign(tangent_dim(g), 2.0);
        spec.rates[0] = 1.0;
        if (g == Group::SO3 || g == Group::S2) spec.rates.assign(tangent_dim(g), 1.5);  // one ball: equal rates
        spec.latent_speed = 0.4;
      }
      const VectorField f = spline_field(g, 7, spec);
      VectorField::Workspace ws(f);
      const Vector K = f.latent_rates();
      double worst = 0;
      for (int trial = 0; trial < 30; ++trial) {
        const Eigen::MatrixXd x = random_pose_of(f, gen, 0.8);
        const Vector v = f.velocity(ws, x);
        const Vector y = f.latent(ws, x);
        const double h = 1e-5;
        const Vector dy = (f.latent(ws, move(g, x, v, h)) - f.latent(ws, move(g, x, v, -h))) / (2 * h);
        Vector ky = K.cwiseProduct(y);
        if (options) ky /= std::sqrt(1 + ky.squaredNorm() / (0.4 * 0.4));
        worst = std::max(worst, (dy + ky).norm() / ky.norm());
      }
      EXPECT_LT(worst, 1e-6);
    }
}

TEST(SplineFlow, InverseIsExactBothWays) {
  std::mt19937 gen(17);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    SplineSpec spec;
    spec.bias_scale = 2.0;
    spec.bins = 16;
    const VectorField f = spline_field(g, 9, spec);
    VectorField::Workspace ws(f);
    double forward_back = 0, back_forward = 0;
    for (int trial = 0; trial < 500; ++trial) {
      const Vector u = random_u(f, gen);
      const Vector fu = f.flow(ws, u);
      EXPECT_TRUE(in_domain(f, fu));  // F maps the domain into itself
      forward_back = std::max(forward_back, max_abs(f.inverse_flow(ws, fu) - u));
      const Vector v = random_u(f, gen);
      const Vector pre = f.inverse_flow(ws, v);
      EXPECT_TRUE(in_domain(f, pre));  // ... and onto: every point has a preimage in it
      back_forward = std::max(back_forward, max_abs(f.flow(ws, pre) - v));
    }
    EXPECT_LE(forward_back, 1e-12);
    EXPECT_LE(back_forward, 1e-12);
    // tol and max_iter do not matter: the inverse is exact
    const Vector u = random_u(f, gen);
    EXPECT_EQ(f.inverse_flow(ws, f.flow(ws, u), 0.5, 1), f.inverse_flow(ws, f.flow(ws, u)));
  }
}

TEST(SplineFlow, IdentityWithUnitJacobianOnTheBoundaryAndOutside) {
  std::mt19937 gen(19);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    SplineSpec spec;
    spec.bias_scale = 5.0;
    const VectorField f = spline_field(g, 11, spec);
    VectorField::Workspace ws(f);
    const int d = f.dim(), np = f.position_dim();
    const Matrix I = Matrix::Identity(d, d);
    double sphere_f = 0, sphere_j = 0, near_j = 0;
    for (int trial = 0; trial < 300; ++trial) {
      Matrix J;
      // a box face: exactly the identity
      if (np > 0) {
        Vector u = random_u(f, gen);
        u(trial % np) = trial % 2 ? 1.0 : -1.0;
        EXPECT_EQ(f.flow(ws, u, &J), u);
        EXPECT_EQ(J, I);
      }
      // the ball's sphere |u_r| = 1 (in floating point within an ulp of it: the identity to rounding)
      Vector u = random_u(f, gen);
      u.tail(d - np).normalize();
      sphere_f = std::max(sphere_f, max_abs(f.flow(ws, u, &J) - u));
      sphere_j = std::max(sphere_j, max_abs(J - I));
      // C1 across the boundary: J -> I from inside
      Vector in = u;
      in.tail(d - np) *= 1 - 1e-4;
      f.flow(ws, in, &J);
      near_j = std::max(near_j, max_abs(J - I));
      // outside: exactly the identity
      Vector out = 3.0 * random_u(f, gen, 1.0);
      if (in_domain(f, out)) continue;
      EXPECT_EQ(f.flow(ws, out, &J), out);
      EXPECT_EQ(J, I);
      EXPECT_EQ(f.inverse_flow(ws, out), out);
    }
    EXPECT_LE(sphere_f, 1e-15);
    EXPECT_LE(sphere_j, 1e-12);
    EXPECT_LT(near_j, 1e-2);
  }
}

TEST(SplineFlow, BijectionOfTheDomainWithParametersScaled100) {
  // Saturated conditioners (biases x100): the most extreme splines the slope bound allows.
  std::mt19937 gen(23);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    SplineSpec spec;
    spec.bias_scale = 100.0;
    const VectorField f = spline_field(g, 13, spec);
    VectorField::Workspace ws(f);
    double round_trip = 0, det_min = kInf;
    for (int trial = 0; trial < 1000; ++trial) {
      const Vector u = random_u(f, gen);
      Matrix J;
      const Vector fu = f.flow(ws, u, &J);
      EXPECT_TRUE(in_domain(f, fu));
      round_trip = std::max(round_trip, max_abs(f.inverse_flow(ws, fu) - u));
      det_min = std::min(det_min, J.determinant());
    }
    EXPECT_LE(round_trip, 1e-12);
    EXPECT_GT(det_min, 0.0);  // no fold
  }
}

TEST(SplineFlow, SingularValuesOfTheJacobianAreWithinTheCertificate) {
  std::mt19937 gen(29);
  for (Group g : kGroups)
    for (double bias_scale : {3.0, 100.0}) {
      SCOPED_TRACE(liesvf::group_name(g));
      SCOPED_TRACE(bias_scale);
      SplineSpec spec;
      spec.bias_scale = bias_scale;
      const VectorField f = spline_field(g, 15, spec);
      VectorField::Workspace ws(f);
      const ConditioningBounds& c = f.conditioning();
      double s_lo = kInf, s_hi = 0, det_lo = kInf, det_hi = 0;
      for (int trial = 0; trial < 2000; ++trial) {
        Matrix J;
        f.flow(ws, random_u(f, gen), &J);
        const Eigen::VectorXd s = singular_values(Eigen::MatrixXd(J));
        s_lo = std::min(s_lo, s.minCoeff());
        s_hi = std::max(s_hi, s.maxCoeff());
        const double det = std::abs(J.determinant());
        det_lo = std::min(det_lo, det);
        det_hi = std::max(det_hi, det);
      }
      EXPECT_GE(s_lo, c.sigma_min * (1 - 1e-12));
      EXPECT_LE(s_hi, c.sigma_max * (1 + 1e-12));
      EXPECT_GE(det_lo, c.det_min * (1 - 1e-12));
      EXPECT_LE(det_hi, c.det_max * (1 + 1e-12));
    }
}

TEST(SplineFlow, TargetIsExactlyTheEquilibrium) {
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    SplineSpec spec;
    spec.target = identity_target(g);
    const VectorField f = spline_field(g, 17, spec);
    VectorField::Workspace ws(f);
    const Vector f0 = f.flow(ws, Vector::Zero(f.dim()));
    EXPECT_GT(max_abs(f0), 1e-3);  // y* = D F(0) is not 0 in general: the latent is measured from it
    ASSERT_EQ(max_abs(f.chart(f.target())), 0.0);
    EXPECT_EQ(max_abs(f.latent(ws, f.target())), 0.0);
    EXPECT_EQ(max_abs(f.velocity(ws, f.target())), 0.0);
    EXPECT_EQ(f.potential(ws, f.target()), 0.0);
    EXPECT_EQ(max_abs(f.chart_velocity(ws, Vector::Zero(f.dim()))), 0.0);
    // a random goal too: its chart is exactly 0 (R^T R is exactly symmetric, so the rotation logs are 0; the S2
    // log at its base is 0 by definition, where R_b^T b would be e_z only to rounding)
    const VectorField moved = spline_field(g, 17);
    ASSERT_EQ(max_abs(moved.chart(moved.target())), 0.0);
    EXPECT_EQ(max_abs(moved.latent(ws, moved.target())), 0.0);
    EXPECT_EQ(max_abs(moved.velocity(ws, moved.target())), 0.0);
    // latent(x) = D (F(u) - F(0))
    std::mt19937 gen(3);
    const Eigen::MatrixXd x = random_pose_of(f, gen, 0.9);
    const Vector u = f.chart(x).cwiseQuotient(f.chart_scale());
    EXPECT_EQ(f.latent(ws, x), Vector(f.chart_scale().cwiseProduct(f.flow(ws, u) - f0)));
  }
}

TEST(SplineFlow, PotentialDecreasesAlongTheField) {
  std::mt19937 gen(31);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    SplineSpec spec;
    spec.bias_scale = 2.0;
    if (g == Group::SE3) spec.rates = {1, 5, 5, 2, 2, 2};
    const VectorField f = spline_field(g, 19, spec);
    VectorField::Workspace ws(f);
    int steps = 0;
    for (int start = 0; start < 10; ++start) {
      Eigen::MatrixXd x = random_pose_of(f, gen, 0.9);
      double prev = f.potential(ws, x);
      for (int k = 0; k < 300 && prev > 1e-12; ++k, ++steps) {
        x = move(g, x, f.velocity(ws, x), 1e-3);  // one explicit Euler step on the group
        const double cur = f.potential(ws, x);
        ASSERT_LT(cur, prev) << "start " << start << ", step " << k;
        prev = cur;
      }
    }
    EXPECT_GT(steps, 1000);
  }
}

TEST(SplineFlow, EvaluationDoesNotAllocate) {
  if (!kMallocHooked) GTEST_LOG_(INFO) << "no malloc hook on this platform: counting operator new only";
  std::mt19937 gen(37);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    SplineSpec spec;
    spec.hidden = {200, 64};  // wide enough that a dynamic product would use heap buffers
    spec.bins = 64;
    spec.rates.assign(tangent_dim(g), 2.0);
    spec.latent_speed = 0.5;
    spec.speed_factor = true;
    spec.speed_hidden = {200, 64};
    const VectorField f = spline_field(g, 21, spec);
    ASSERT_TRUE(f.has_speed_factor());
    VectorField::Workspace ws(f);
    const Eigen::MatrixXd x = random_pose_of(f, gen, 0.9);
    std::mt19937 tgen(5);
    const Eigen::MatrixXd T2 = random_target(g, tgen);
    const Vector z = f.chart(x);
    const Vector u = z.cwiseQuotient(f.chart_scale());
    double sink = 0;
    const long n = allocations_during([&] {
      for (int i = 0; i < 3; ++i) {
        sink += f.velocity(ws, x).sum();
        sink += f.velocity(ws, x, T2).sum();
        sink += f.latent(ws, x).sum();
        sink += f.potential(ws, x, T2);
        sink += f.flow_jacobian(ws, x).sum();
        sink += f.chart_velocity(ws, z).sum();
        Matrix J;
        sink += f.flow(ws, u, &J).sum() + J.sum();
        sink += f.inverse_flow(ws, u).sum();
        Vector out;
        sink += f.try_velocity(ws, x, T2, out) ? out.sum() : 0;
      }
    });
    EXPECT_EQ(n, 0);
    EXPECT_TRUE(std::isfinite(sink));
  }
  // the counter sees allocations (so that the zeros above mean something)
  EXPECT_GT(allocations_during([] { Eigen::MatrixXd probe(50, 50); probe.setZero(); }), 0);
}

TEST(SplineFlow, WorkspaceMustFitTheFlow) {
  const VectorField spline = spline_field(Group::SE3, 23);
  const VectorField euler = field_for(Group::SE3, 23);
  VectorField::Workspace euler_ws(euler), spline_ws(spline);
  const Eigen::MatrixXd x = spline.target();
  EXPECT_THROW(spline.velocity(euler_ws, x), ShapeError);
  EXPECT_THROW(euler.velocity(spline_ws, x), ShapeError);
  Vector out;
  EXPECT_FALSE(spline.try_velocity(euler_ws, x, x, out));
  SplineSpec more_bins;
  more_bins.bins = 9;
  EXPECT_THROW(spline_field(Group::SE3, 23, more_bins).velocity(spline_ws, x), ShapeError);
  // another spline field of the same sizes shares workspaces
  const VectorField other = spline_field(Group::SE3, 24);
  EXPECT_NO_THROW(other.velocity(spline_ws, other.target()));
}


// ---------------------------------------------------------------------------------------------------------------
// bad files

namespace {
FieldFile good_spline(Group g = Group::SE3) {
  SplineSpec s;
  s.group = g;
  s.hidden = {4};
  s.bins = 5;
  return make_spline_field(s);
}
}  // namespace

TEST(SplineFlowFile, BadTensors) {
  const FieldFile good = good_spline();
  ASSERT_NO_THROW(VectorField::from_bytes(good.bytes()));
  auto set = [&](const std::string& name, liesvf_test::RawTensor t) { return with_tensor(good, name, std::move(t)); };
  auto drop = [&](const std::string& name) { return without_tensor(good, name); };
  // 12 layers (2 d), one hidden layer of 4: cond.0 [4 x 5], cond.1 [4 x 4]
  for (const char* name : {"flow.0.cond.0.weight", "flow.0.cond.0.bias", "flow.11.cond.1.weight",
                           "flow.11.cond.1.bias", "target", "chart_scale", "kappa"})
    expect_load_error<ModelError>(drop(name), std::string("missing ") + name, name);
  for (const char* name : {"psi.0.weight", "psi_scale", "flow.12.cond.0.bias", "flow.0.cond.2.weight", "extra"})
    expect_load_error<ModelError>(set(name, f64({1}, {0})), std::string("extra ") + name, "unexpected");
  // shapes: the conditioner's input is d - 1, its output K - 1
  expect_load_error<ModelError>(set("flow.3.cond.0.weight", f64({4, 6}, std::vector<double>(24, 0.01))),
                                "input of size d", "flow.3.cond.0.weight");
  expect_load_error<ModelError>(set("flow.3.cond.1.weight", f64({5, 4}, std::vector<double>(20, 0.01))),
                                "output of size K", "flow.3.cond.1.weight");
  expect_load_error<ModelError>(set("flow.3.cond.1.bias", f64({5}, std::vector<double>(5, 0.0))), "bias size");
  expect_load_error<ModelError>(set("flow.3.cond.0.weight", f64({20}, std::vector<double>(20, 0.01))),
                                "weight flattened");
  // non-finite values
  for (double bad : {double(NAN), kInf}) {
    FieldFile f = good;
    f.tensors["flow.5.cond.1.weight"].bytes.replace(8, 8, le_bytes_f64({bad}));
    expect_load_error<ModelError>(f, "non-finite weight", "NaN or inf");
    FieldFile b = good;
    b.tensors["flow.5.cond.0.bias"].bytes.replace(0, 8, le_bytes_f64({bad}));
    expect_load_error<ModelError>(b, "non-finite bias", "NaN or inf");
  }
  // sigma_max > 1: the conditioner's Lipschitz bound fails
  {
    FieldFile f = good;
    RawTensor& w = f.tensors["flow.7.cond.0.weight"];
    std::vector<double> v(w.bytes.size() / 8);
    std::memcpy(v.data(), w.bytes.data(), w.bytes.size());
    for (double& x : v) x *= 1 + 1e-7;
    w.bytes = le_bytes_f64(v);
    expect_load_error<ModelError>(f, "spectral norm 1 + 1e-7", "sigma_max");
  }
  // the ball's rates must be equal (SE3: rotation axes 3..5); the box axes may differ
  expect_load_error<ModelError>(set("kappa", f64({6}, {1, 1, 1, 1, 2, 1})), "unequal rotation rates",
                                "equal latent rates");
  EXPECT_NO_THROW(VectorField::from_bytes(set("kappa", f64({6}, {1, 5, 5, 2, 2, 2})).bytes()));
  FieldFile so3 = good_spline(Group::SO3);
  so3.tensors["kappa"] = f64({3}, {1, 2, 1});
  expect_load_error<ModelError>(so3, "SO3 unequal rates", "equal latent rates");
  FieldFile s2 = good_spline(Group::S2);
  s2.tensors["kappa"] = f64({2}, {1, 1.5});
  expect_load_error<ModelError>(s2, "S2 unequal rates", "equal latent rates");
  FieldFile se2 = good_spline(Group::SE2);  // one rotation axis: an interval, any rates
  se2.tensors["kappa"] = f64({3}, {1, 10, 10});
  EXPECT_NO_THROW(VectorField::from_bytes(se2.bytes()));
  // SO2 has only flow.{l}.cond.0.bias [K-1]
  const FieldFile so2 = good_spline(Group::SO2);
  ASSERT_NO_THROW(VectorField::from_bytes(so2.bytes()));
  {
    FieldFile f = so2;
    f.tensors["flow.0.cond.0.weight"] = f64({4, 0}, {});
    expect_load_error<ModelError>(f, "SO2 with a weight", "unexpected");
    f = so2;
    f.tensors["flow.0.cond.0.bias"] = f64({5}, std::vector<double>(5, 0.0));
    expect_load_error<ModelError>(f, "SO2 bias size", "flow.0.cond.0.bias");
    f = so2;
    f.meta["hidden"] = "4";
    expect_load_error<ModelError>(f, "SO2 with hidden widths", "hidden");
  }
}

TEST(SplineFlowFile, BadMetadata) {
  const FieldFile good = good_spline();
  auto with = [&](const std::string& k, const std::string& v) {
    FieldFile f = good;
    f.meta[k] = v;
    return f;
  };
  for (const char* key : {"format", "format_version", "flow_layers", "spline_bins", "spline_log_slope",
                          "conditioner_lipschitz", "hidden", "bounds", "activation", "bound_slope_min",
                          "bound_slope_max", "bound_det_min", "bound_det_max", "bound_sigma_min", "bound_sigma_max"}) {
    FieldFile f = good;
    f.meta.erase(key);
    expect_load_error<ModelError>(f, std::string("missing ") + key);
    expect_load_error<ModelError>(with(key, "x"), std::string("garbage ") + key);
  }
  {  // without `flow` the file is an Euler file (and lacks steps, psi.*)
    FieldFile f = good;
    f.meta.erase("flow");
    expect_load_error<ModelError>(f, "no flow entry");
  }
  expect_load_error<ModelError>(with("format_version", "1"), "spline as version 1", "format_version 2");
  expect_load_error<ModelError>(with("format_version", "4"), "newer version", "newer");
  expect_load_error<ModelError>(with("flow", "rational-quadratic"), "unknown flow", "flow");
  // the certificate's entries must be the recomputed ones
  for (const char* key : {"bound_slope_min", "bound_slope_max", "bound_det_min", "bound_det_max", "bound_sigma_min",
                          "bound_sigma_max"}) {
    const double v = std::stod(good.meta.at(key));
    expect_load_error<ModelError>(with(key, num(v * (1 + 1e-7))), std::string("off ") + key, key);
    expect_load_error<ModelError>(with(key, num(v * (1 - 1e-7))), std::string("off ") + key, key);
    for (const char* bad : {"nan", "inf", "0", "-1"}) expect_load_error<ModelError>(with(key, bad), key);
    EXPECT_NO_THROW(VectorField::from_bytes(with(key, num(v * (1 + 1e-11))).bytes()));  // within 1e-9
  }
  // ranges
  for (const char* v : {"-0.1", "20.5", "nan", "inf"})
    expect_load_error<ModelError>(with("spline_log_slope", v), std::string("E = ") + v, "spline_log_slope");
  for (const char* v : {"0", "-1", "2e6", "nan"})
    expect_load_error<ModelError>(with("conditioner_lipschitz", v), std::string("L_c = ") + v,
                                  "conditioner_lipschitz");
  for (const char* v : {"1", "0", "4097", "8.5"})
    expect_load_error<ModelError>(with("spline_bins", v), std::string("bins = ") + v, "spline_bins");
  for (const char* v : {"0", "-2", "10001"})
    expect_load_error<ModelError>(with("flow_layers", v), std::string("layers = ") + v, "flow_layers");
  // contradicting the tensors (flow_layers with the certificate of that many layers)
  auto with_layers = [&](int layers) {
    FieldFile f = with("flow_layers", std::to_string(layers));
    const ConditioningBounds c = certificate(6, 3, layers, 0.8, 3.0);
    f.meta["bound_det_min"] = num(c.det_min);
    f.meta["bound_det_max"] = num(c.det_max);
    f.meta["bound_sigma_min"] = num(c.sigma_min);
    f.meta["bound_sigma_max"] = num(c.sigma_max);
    return f;
  };
  expect_load_error<ModelError>(with("flow_layers", "11"), "the certificate of 12 layers", "bound_");
  expect_load_error<ModelError>(with_layers(11), "one layer fewer than the tensors", "unexpected");
  expect_load_error<ModelError>(with_layers(13), "one layer more than the tensors", "missing");
  expect_load_error<ModelError>(with("spline_bins", "6"), "bins vs shapes");
  expect_load_error<ModelError>(with("hidden", "4,4"), "hidden vs tensors");
  expect_load_error<ModelError>(with("hidden", "5"), "hidden vs shapes");
  expect_load_error<ModelError>(with("group", "SO3"), "group contradicts the shapes");
  // Euler-only entries are not needed, and ignored when present
  EXPECT_NO_THROW(VectorField::from_bytes(with("steps", "x").bytes()));
}

TEST(SplineFlowFile, BoundsOutsideTheDoubleRange) {
  // E = 20 over 20 layers: s_max^L = e^800 overflows, s_min^L underflows to 0; at E = 18 s_min^L = e^-720 is
  // subnormal (few digits): both must have left the normal range, on the same side.
  for (double E : {20.0, 18.0}) {
    SCOPED_TRACE(E);
    SplineSpec spec;
    spec.group = Group::SO2;
    spec.target = identity_target(Group::SO2);  // J_F may underflow: evaluate where F(u) - F(0) is exactly 0
    spec.layers = 20;
    spec.log_slope = E;
    FieldFile f = make_spline_field(spec);
    const VectorField field = VectorField::from_bytes(f.bytes());
    const ConditioningBounds& c = field.conditioning();
    EXPECT_LT(c.det_min, std::numeric_limits<double>::min());
    EXPECT_EQ(c.det_max, E == 20.0 ? kInf : std::pow(std::exp(2 * E), 20));
    VectorField::Workspace ws(field);
    EXPECT_EQ(max_abs(field.velocity(ws, field.target())), 0.0);
    f.meta["bound_det_min"] = "0";  // an underflowed bound written as 0
    EXPECT_NO_THROW(VectorField::from_bytes(f.bytes()));
    f.meta["bound_det_min"] = "1e-300";
    expect_load_error<ModelError>(f, "det_min in the normal range", "bound_det_min");
    if (E == 20.0) {
      f = make_spline_field(spec);
      f.meta["bound_det_max"] = "1.7976931348623157e308";
      expect_load_error<ModelError>(f, "finite det_max where it overflows", "bound_det_max");
    }
  }
}

TEST(SplineFlowFile, RandomBitFlipsGiveTypedErrors) {
  const BitFlips r = random_bit_flips(good_spline(Group::S2).bytes(), 2000, 43);
  EXPECT_GT(r.rejected, 500);
  EXPECT_GT(r.loaded, 0);
}

// ---------------------------------------------------------------------------------------------------------------
// the learned speed factor s(y): a positive scalar on the latent velocity, so the field is s times the field without
// it (the same paths, the same Lyapunov function), s within speed_range everywhere
TEST(SpeedFactor, ScalesTheVelocityWithinItsRange) {
  std::mt19937 gen(41);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    SplineSpec spec;
    spec.group = g;
    spec.seed = 43;
    spec.latent_speed = 0.7;
    const VectorField plain = VectorField::from_bytes(make_spline_field(spec).bytes());
    spec.speed_factor = true;
    spec.speed_hidden = {6, 5};
    const VectorField fast = VectorField::from_bytes(make_spline_field(spec).bytes());
    ASSERT_TRUE(fast.has_speed_factor());
    EXPECT_FALSE(plain.has_speed_factor());
    EXPECT_EQ(plain.speed_range()[0], 1.0);
    EXPECT_EQ(fast.speed_range()[0], 0.25);
    EXPECT_EQ(fast.speed_range()[1], 3.0);
    VectorField::Workspace wp(plain), wf(fast);
    double s_lo = kInf, s_hi = 0;
    for (int i = 0; i < 200; ++i) {
      const Eigen::MatrixXd x = random_pose_of(plain, gen, 0.95);
      const Vector v = plain.velocity(wp, x), w = fast.velocity(wf, x);
      if (v.norm() < 1e-9) continue;
      const double s = w.dot(v) / v.squaredNorm();
      EXPECT_LT((w - s * v).norm(), 1e-12 * std::max(1.0, w.norm())) << "not parallel";
      EXPECT_GE(s, 0.25 * (1 - 1e-12));
      EXPECT_LE(s, 3.0 * (1 + 1e-12));
      s_lo = std::min(s_lo, s);
      s_hi = std::max(s_hi, s);
      EXPECT_EQ(plain.latent(wp, x), fast.latent(wf, x));  // the latent, hence the potential, is unchanged
    }
    EXPECT_GT(s_hi - s_lo, 0.05) << "the speed factor should vary over the domain";
    EXPECT_EQ(fast.velocity(wf, fast.target()).norm(), 0.0);  // still exactly 0 at the target
  }
}

TEST(SpeedFactorFile, BadTensorsAndVersion) {
  SplineSpec spec;
  spec.group = Group::SE3;
  spec.speed_factor = true;
  spec.speed_hidden = {4};
  const FieldFile good = make_spline_field(spec);
  ASSERT_NO_THROW(VectorField::from_bytes(good.bytes()));
  auto set = [&](const std::string& name, liesvf_test::RawTensor t) { return with_tensor(good, name, std::move(t)); };
  auto drop = [&](const std::string& name) { return without_tensor(good, name); };
  for (const auto& r : std::vector<std::vector<double>>{{0, 1}, {-1, 2}, {2, 1}, {1, 1}, {0.5, kInf}})
    expect_load_error<ModelError>(set("speed_range", f64({2}, r)), "bad speed_range", "speed_range");
  expect_load_error<ModelError>(set("speed_range", f64({1}, {2})), "speed_range shape", "speed_range");
  expect_load_error<ModelError>(drop("speed.0.weight"), "no layers", "speed.0");
  expect_load_error<ModelError>(drop("speed.1.bias"), "missing bias", "speed.1.bias");
  expect_load_error<ModelError>(drop("speed_range"), "tensors without a range", "unexpected");
  expect_load_error<ModelError>(set("speed.2.bias", f64({1}, {0})), "extra bias", "unexpected");
  // the chain d -> 4 -> 1
  expect_load_error<ModelError>(set("speed.0.weight", f64({4, 5}, std::vector<double>(20, 0.1))), "input size",
                                "speed.0.weight");
  expect_load_error<ModelError>(set("speed.1.weight", f64({2, 4}, std::vector<double>(8, 0.1))), "output size",
                                "speed.1.weight");
  expect_load_error<ModelError>(set("speed.1.bias", f64({2}, {0, 0})), "bias size", "speed.1.bias");
  for (double bad : {double(NAN), kInf}) {
    FieldFile f = good;
    f.tensors["speed.0.weight"].bytes.replace(8, 8, le_bytes_f64({bad}));
    expect_load_error<ModelError>(f, "non-finite weight", "NaN or inf");
  }
  FieldFile old = good;
  old.meta["format_version"] = "2";
  expect_load_error<ModelError>(old, "speed factor in a version-2 file", "format_version 3");
}
