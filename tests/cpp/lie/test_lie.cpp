// Over 500 lines: one typed suite over the four group structs runs every reference check below (a file per
// group would copy them).
// Tests of the Lie-group core (cpp/include/liesvf/lie). One typed suite runs over the library's group structs
// lie::SO2, SO3, SE2, SE3 (group_base.hpp); S2 and the scalar coefficients have their own tests.
// References are independent of the code under test where it matters:
//   - Exp against the matrix exponential of hat(xi) (Eigen's expm, long double);
//   - every Jacobian against central finite differences of its defining relation, evaluated in long double;
//   - the coefficient functions (where the Taylor branches live) against a generic high-order series written
//     here from the general term, and long double closed forms where those do not cancel;
//   - full functions in the hard bands against the long double instantiation of the same templates (this
//     catches rounding/cancellation in the assembly; truncation is covered by the coefficient test).
// The worst error of every check is printed so that it shows in the test log.
// Over 500 lines: one typed suite runs each body for every group (a file per group would copy the bodies).
#include <gtest/gtest.h>

#include <cmath>
#include <iomanip>
#include <iostream>
#include <limits>
#include <random>
#include <vector>
#include <string>
#include <unsupported/Eigen/MatrixFunctions>

#include "liesvf/lie/lie.hpp"

using namespace liesvf;
using LD = long double;

namespace {

constexpr int kSamples = 10000;
constexpr double kPi = 3.14159265358979323846;

template <class A, class B>
double max_abs_diff(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  return static_cast<double>((a.template cast<LD>() - b.template cast<LD>()).cwiseAbs().maxCoeff());
}
/// Normwise relative error max|a - b| / max(max|b|, floor).
template <class A, class B>
double rel_err(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b, double floor = 1e-300) {
  const double scale = std::max(static_cast<double>(b.template cast<LD>().cwiseAbs().maxCoeff()), floor);
  return max_abs_diff(a, b) / scale;
}
template <class M>
bool finite(const Eigen::MatrixBase<M>& m) {
  return lie::all_finite(m);
}

struct Worst {
  std::string label;
  double value = 0;
  explicit Worst(std::string l) : label(std::move(l)) {}
  void add(double e) {
    if (!(e <= value)) value = e;  // NaN sticks
  }
  ~Worst() { std::cout << "  [worst] " << std::left << std::setw(48) << label << " " << value << "\n"; }
};

double log_uniform(std::mt19937_64& g, double lo, double hi) {
  std::uniform_real_distribution<double> u(std::log(lo), std::log(hi));
  return std::exp(u(g));
}
Eigen::Vector3d random_unit3(std::mt19937_64& g) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Vector3d v(n(g), n(g), n(g));
  return v / v.norm();
}
/// Angles in the three regimes: generic [0, pi), near 0 [0, 1e-6], near pi [pi - 1e-4, pi).
enum class Band { Generic, Near0, NearPi };
double random_angle(std::mt19937_64& g, Band band) {
  std::uniform_real_distribution<double> u(0, 1);
  switch (band) {
    case Band::Near0:
      return u(g) < 0.5 ? 1e-6 * u(g) : log_uniform(g, 1e-300, 1e-6);
    case Band::NearPi: {
      const double d = u(g) < 0.5 ? 1e-4 * u(g) : log_uniform(g, 1e-16, 1e-4);
      const double t = kPi - d;
      return t < kPi ? t : std::nextafter(kPi, 0.0);
    }
    default:
      return kPi * u(g);
  }
}
Band band_of(int i) { return static_cast<Band>(i % 3); }
const char* band_name(Band b) { return b == Band::Near0 ? "near0" : b == Band::NearPi ? "nearpi" : "generic"; }

// ---------------------------------------------------------------------------------------------------------------
// The typed suite runs over the library's group structs (liesvf/lie/group_base.hpp): their sizes and maps, plus
// the samplers below, written once from those sizes (a rotation part of a given angle, a translation part).
// ---------------------------------------------------------------------------------------------------------------
template <class G>
class LieGroup : public ::testing::Test {
 protected:
  using Tan = typename G::template Tangent<double>;
  using Pose = typename G::template Pose<double>;
  std::mt19937_64 g{0x5eed + G::kDof * 7 + G::kPoseRows};

  /// A rotation part with angle theta (random sign / axis) and, for a rigid motion, a random translation part.
  Tan tangent(double theta) {
    Tan x;
    if constexpr (G::kRotDof == 1) {
      x(G::kRotBegin) = std::uniform_int_distribution<int>(0, 1)(g) ? theta : -theta;
    } else {
      x.template segment<3>(G::kRotBegin) = theta * random_unit3(g);
    }
    std::normal_distribution<double> n(0, 1);
    const double scale = log_uniform(g, 1e-6, 5.0);
    for (int k = 0; k < G::kPosDof; ++k) x(k) = scale * n(g);
    return x;
  }
  Tan sample(int i) { return tangent(random_angle(g, band_of(i))); }
  static typename G::template Tangent<LD> L(const Tan& x) { return x.template cast<LD>(); }
  static std::string tag(const char* what) { return std::string(G::kName) + " " + what; }

  /// An exact rotation by pi, and the principal Log the convention prescribes for it: SO(2) pi; SO(3) the axis
  /// whose largest-magnitude component is positive; a rigid motion's translation part v solves V(w) v = p, with
  /// V the forward Jacobian's rotation-only block (not the closed-form inverse under test).
  Pose pose_at_pi(Tan& expected) {
    Pose X = Pose::Identity();
    expected.setZero();
    if constexpr (G::kRotDof == 1) {
      X.template topLeftCorner<2, 2>() = -Eigen::Matrix2d::Identity();
      expected(G::kRotBegin) = kPi;
    } else {
      Eigen::Vector3d n = random_unit3(g);
      if (g() % 4 == 0) n = Eigen::Vector3d::Unit(int(g() % 3)) * (g() % 2 ? 1.0 : -1.0);  // axis-aligned cases
      Eigen::Matrix3d R = 2 * n * n.transpose() - Eigen::Matrix3d::Identity();
      R = (R + R.transpose()).eval() / 2;  // exactly symmetric: the angle is exactly pi
      int k = 0;
      n.cwiseAbs().maxCoeff(&k);
      X.template topLeftCorner<3, 3>() = R;
      expected.template segment<3>(G::kRotBegin) = kPi * (n(k) > 0 ? n : Eigen::Vector3d(-n));
    }
    if constexpr (G::kRigid) {
      constexpr int P = G::kPosDof;
      std::normal_distribution<double> nd(0, 1);
      Eigen::Matrix<double, P, 1> p;
      for (int k = 0; k < P; ++k) p(k) = nd(g);
      X.template topRightCorner<P, 1>() = p;
      const Eigen::Matrix<double, P, P> V = G::left_jacobian(expected).template topLeftCorner<P, P>();
      expected.template head<P>() = V.lu().solve(p);
    }
    return X;
  }

  /// act(X, p) against the (homogeneous) matrix product.
  double act_err(const Pose& X) {
    const Eigen::Matrix<double, G::kRotDim, 1> p = (3 * random_unit3(g)).template head<G::kRotDim>();
    Eigen::Matrix<double, G::kPoseRows, 1> ph = Eigen::Matrix<double, G::kPoseRows, 1>::Ones();
    ph.template head<G::kRotDim>() = p;
    return max_abs_diff(G::act(X, p), (X * ph).template head<G::kRotDim>());
  }
};
using Groups = ::testing::Types<lie::SO2, lie::SO3, lie::SE2, lie::SE3>;
TYPED_TEST_SUITE(LieGroup, Groups);

// exp(log(X)) = X for random poses; log(exp(xi)) = xi for xi inside the chart (angle < pi). Within ~1e-12 of
// pi the sign of the axis is below the rounding of X itself (sin(angle) ~ eps): there only the angle is compared.
TYPED_TEST(LieGroup, RoundTrips) {
  using G = TypeParam;
  Worst w1(this->tag("exp(log(X)) - X, max-abs")), w2(this->tag("log(exp(xi)) vs xi, relative"));
  for (int i = 0; i < kSamples; ++i) {
    const auto xi = this->sample(i);
    const auto X = G::exp(xi);
    const double e1 = max_abs_diff(G::exp(G::log(X)), X) / std::max(1.0, X.cwiseAbs().maxCoeff());
    const double e2 = kPi - G::rotation_angle(xi) < 1e-12 ? std::abs(G::rotation_angle(G::log(X)) - G::rotation_angle(xi)) / kPi
                                                 : rel_err(G::log(X), xi);
    w1.add(e1);
    w2.add(e2);
    ASSERT_LT(e1, 1e-13) << "xi = " << xi.transpose();
    ASSERT_LT(e2, 1e-12) << "xi = " << xi.transpose();
  }
}

// Exp = expm(hat(xi)) (the definition) against Eigen's matrix exponential in long double.
TYPED_TEST(LieGroup, ExpIsMatrixExponential) {
  using G = TypeParam;
  Worst w(this->tag("exp(xi) vs expm(hat(xi)), relative"));
  for (int i = 0; i < kSamples / 5; ++i) {
    const auto xi = this->sample(i);
    const typename G::template Pose<LD> ref = G::hat(this->L(xi)).exp();
    const double e = rel_err(G::exp(xi), ref);
    w.add(e);
    ASSERT_LT(e, 1e-13) << "xi = " << xi.transpose();
  }
}

// hat / vee are inverse; hat(Ad(X) xi) = X hat(xi) X^-1; inverse/compose/act are consistent.
TYPED_TEST(LieGroup, HatVeeAdjointInverseCompose) {
  using G = TypeParam;
  Worst wa(this->tag("hat(Ad xi) - X hat(xi) X^-1")), wi(this->tag("X X^-1 - I")), wc(this->tag("act vs X p"));
  for (int i = 0; i < kSamples; ++i) {
    const auto xi = this->sample(i);
    const auto X = G::exp(this->sample(i + 1));
    ASSERT_EQ(G::vee(G::hat(xi)), xi);
    const auto lhs = G::hat(typename G::template Tangent<double>(G::adjoint(X) * xi));
    const typename G::template Pose<double> rhs = X * G::hat(xi) * G::inverse(X);
    const double ea = max_abs_diff(lhs, rhs) / std::max(1.0, rhs.cwiseAbs().maxCoeff());
    const double ei = max_abs_diff(G::compose(X, G::inverse(X)), G::template Pose<double>::Identity());
    const double ec = this->act_err(X);
    wa.add(ea);
    wi.add(ei);
    wc.add(ec);
    ASSERT_LT(ea, 1e-13);
    ASSERT_LT(ei, 1e-13);
    ASSERT_LT(ec, 1e-13);
    ASSERT_LT(max_abs_diff(G::compose(X, X), X * X), 1e-13);
  }
}

// J_r and J_l against central differences of Exp(xi + d) = Exp(xi) Exp(J_r d) = Exp(J_l d) Exp(xi), compared in
// the tangent via log (long double, h = 1e-6: error ~1e-12); J_l = Ad(Exp xi) J_r; J J^-1 = I.
TYPED_TEST(LieGroup, JacobiansAgainstFiniteDifferences) {
  using G = TypeParam;
  constexpr int D = G::kDof;
  using JL = typename G::template Jacobian<LD>;
  using TL = typename G::template Tangent<LD>;
  Worst wr(this->tag("J_r vs finite differences")), wl(this->tag("J_l vs finite differences"));
  Worst wad(this->tag("J_l - Ad(Exp xi) J_r")), winv(this->tag("J J^-1 - I (l and r)"));
  const LD h = 1e-6L;
  for (int i = 0; i < kSamples; ++i) {
    const auto xi = this->sample(i);
    const TL x = this->L(xi);
    const auto X = G::exp(x);
    const auto Xi = G::inverse(X);
    JL fr, fl;
    for (int k = 0; k < D; ++k) {
      const TL dk = TL::Unit(k) * h;
      const auto Xp = G::exp(TL(x + dk)), Xm = G::exp(TL(x - dk));
      fr.col(k) = (G::log(G::compose(Xi, Xp)) - G::log(G::compose(Xi, Xm))) / (2 * h);
      fl.col(k) = (G::log(G::compose(Xp, Xi)) - G::log(G::compose(Xm, Xi))) / (2 * h);
    }
    const auto Jr = G::right_jacobian(xi), Jl = G::left_jacobian(xi), Jri = G::right_jacobian_inv(xi), Jli = G::left_jacobian_inv(xi);
    const double er = rel_err(Jr, fr, 1.0), el = rel_err(Jl, fl, 1.0);
    const double ead = rel_err(Jl, typename G::template Jacobian<double>(G::adjoint(G::exp(xi)) * Jr), 1.0);
    using JD = typename G::template Jacobian<double>;
    const double einv = std::max({max_abs_diff(JD(Jl * Jli), JD::Identity()), max_abs_diff(JD(Jli * Jl), JD::Identity()),
                                  max_abs_diff(JD(Jr * Jri), JD::Identity()), max_abs_diff(JD(Jri * Jr), JD::Identity())}) /
                        std::max({1.0, Jl.cwiseAbs().maxCoeff(), Jli.cwiseAbs().maxCoeff()});
    wr.add(er);
    wl.add(el);
    wad.add(ead);
    winv.add(einv);
    ASSERT_LT(er, 1e-9) << "xi = " << xi.transpose();
    ASSERT_LT(el, 1e-9) << "xi = " << xi.transpose();
    ASSERT_LT(ead, 1e-13) << "xi = " << xi.transpose();
    ASSERT_LT(einv, 1e-13) << "xi = " << xi.transpose();
  }
}

// Accuracy in the hard bands against the long double instantiation of the same templates.
TYPED_TEST(LieGroup, HardBandsAgainstLongDouble) {
  using G = TypeParam;
  for (Band band : {Band::Near0, Band::NearPi}) {
    const std::string b = std::string(" [") + band_name(band) + "]";
    Worst we(this->tag(("exp" + b).c_str())), wlg(this->tag(("log" + b).c_str()));
    Worst wj(this->tag(("J_l, J_r" + b).c_str())), wji(this->tag(("J_l^-1, J_r^-1" + b).c_str()));
    Worst wad(this->tag(("Ad" + b).c_str()));
    for (int i = 0; i < kSamples; ++i) {
      const auto xi = this->tangent(random_angle(this->g, band));
      const auto x = this->L(xi);
      const auto X = G::exp(xi);
      const typename G::template Pose<LD> XL = X.template cast<LD>();
      const double e[] = {rel_err(X, G::exp(x)),
                          rel_err(G::log(X), G::log(XL)),
                          std::max(rel_err(G::left_jacobian(xi), G::left_jacobian(x)), rel_err(G::right_jacobian(xi), G::right_jacobian(x))),
                          std::max(rel_err(G::left_jacobian_inv(xi), G::left_jacobian_inv(x)), rel_err(G::right_jacobian_inv(xi), G::right_jacobian_inv(x))),
                          rel_err(G::adjoint(X), G::adjoint(XL))};
      we.add(e[0]);
      wlg.add(e[1]);
      wj.add(e[2]);
      wji.add(e[3]);
      wad.add(e[4]);
      for (double ei : e) ASSERT_LT(ei, 1e-12) << band_name(band) << " xi = " << xi.transpose();
    }
  }
}

// Angle exactly 0 and exactly pi: no NaN anywhere; Log at exactly pi follows the convention.
TYPED_TEST(LieGroup, ExactZeroAndPi) {
  using G = TypeParam;
  for (int i = 0; i < 200; ++i) {
    for (double theta : {0.0, kPi, -0.0}) {
      auto xi = this->tangent(theta);
      if (i == 0) xi.setZero();
      const auto X = G::exp(xi);
      ASSERT_TRUE(finite(X) && finite(G::log(X)) && finite(G::left_jacobian(xi)) && finite(G::right_jacobian(xi)) && finite(G::left_jacobian_inv(xi)) &&
                  finite(G::right_jacobian_inv(xi)) && finite(G::adjoint(X)))
          << "xi = " << xi.transpose();
      ASSERT_LT(max_abs_diff(G::exp(G::log(X)), X), 1e-13);
    }
    typename G::template Tangent<double> expected;
    const auto X = this->pose_at_pi(expected);
    const auto lx = G::log(X);
    ASSERT_TRUE(finite(lx));
    ASSERT_LT(max_abs_diff(lx, expected), 1e-13) << "log = " << lx.transpose() << " expected " << expected.transpose();
  }
}

// Validation: accepts poses within tolerance, rejects NaN, inf, non-orthonormal, reflections (and bad bottom rows).
TYPED_TEST(LieGroup, Validation) {
  using G = TypeParam;
  using P = typename G::template Pose<double>;
  for (int i = 0; i < 100; ++i) {
    const P X = G::exp(this->sample(i));
    EXPECT_TRUE(G::is_valid(X, lie::kDefaultTolerance));
    EXPECT_NO_THROW(G::validate(X));
    P Y = X;
    Y(0, 0) += 1e-8;  // within tolerance
    EXPECT_TRUE(G::is_valid(Y, lie::kDefaultTolerance));
    Y(0, 0) += 1e-4;
    EXPECT_FALSE(G::is_valid(Y, lie::kDefaultTolerance));
    EXPECT_THROW(G::validate(Y), DomainError);
    for (double bad : {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
      Y = X;
      Y(G::kPoseRows - 1, 0) = bad;
      EXPECT_FALSE(G::is_valid(Y, lie::kDefaultTolerance));
      EXPECT_THROW(G::validate(Y), DomainError);
    }
    Y = X;
    Y.block(0, 0, G::kRotDim, 1) *= -1;  // a reflection: orthonormal, det = -1
    EXPECT_FALSE(G::is_valid(Y, lie::kDefaultTolerance));
    EXPECT_THROW(G::validate(Y), DomainError);
    if (G::kRigid) {  // the bottom row must be [0 ... 0 1]
      Y = X;
      Y(G::kPoseRows - 1, G::kPoseRows - 1) = 1 + 1e-3;
      EXPECT_THROW(G::validate(Y), DomainError);
      Y = X;
      Y(G::kPoseRows - 1, 0) = 1e-3;
      EXPECT_THROW(G::validate(Y), DomainError);
    }
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Scalar coefficients: both sides of every series/closed-form switch, and the whole of [0, pi], against an
// independent reference (generic series from the general term, summed to convergence in long double, below
// 1.5; long double closed forms above, where their cancellation is < 1e-17).
// ---------------------------------------------------------------------------------------------------------------
LD fact(int n) {
  LD f = 1;
  for (int k = 2; k <= n; ++k) f *= k;
  return f;
}
/// sum_j (-1)^j num(j) t^2j / (2j + off)!
template <class F>
LD series_ref(LD t, int off, F num) {
  LD sum = 0, t2j = 1;
  for (int j = 0; j < 40; ++j) {
    sum += (j % 2 ? -1 : 1) * num(j) * t2j / fact(2 * j + off);
    t2j *= t * t;
  }
  return sum;
}
struct CoeffCase {
  const char* name;
  double (*fn)(double);
  LD (*ref)(LD);
};
LD ref_sinc(LD t) { return t < 1.5L ? series_ref(t, 1, [](int) { return 1.0L; }) : std::sin(t) / t; }
LD ref_b(LD t) { return t < 1.5L ? series_ref(t, 2, [](int) { return 1.0L; }) : (1 - std::cos(t)) / (t * t); }
LD ref_c(LD t) { return t < 1.5L ? series_ref(t, 3, [](int) { return 1.0L; }) : (t - std::sin(t)) / (t * t * t); }
LD ref_e(LD t) {
  return t < 1.5L ? series_ref(t, 3, [](int j) { return LD(2 * j + 2); }) : (std::sin(t) - t * std::cos(t)) / (t * t * t);
}
LD ref_q2(LD t) {
  return t < 1.5L ? series_ref(t, 4, [](int) { return 1.0L; }) : (t * t + 2 * std::cos(t) - 2) / (2 * t * t * t * t);
}
LD ref_q3(LD t) {
  return t < 1.5L ? series_ref(t, 5, [](int j) { return LD(j + 1); })
                  : (2 * t - 3 * std::sin(t) + t * std::cos(t)) / (2 * t * t * t * t * t);
}
/// d = |B_2n| t^(2n-2) / (2n)! (Bernoulli numbers) below 0.1, the cot(t/2) closed form above.
LD ref_d(LD t) {
  if (t < 0.1L) {
    const LD k[] = {1.0L / 12, 1.0L / 720, 1.0L / 30240, 1.0L / 1209600, 1.0L / 47900160, 691.0L / 1307674368000.0L};
    LD s = 0, p = 1;
    for (LD c : k) s += c * p, p *= t * t;
    return s;
  }
  return 1 / (t * t) - std::cos(t / 2) / std::sin(t / 2) / (2 * t);
}
LD ref_half_cot(LD t) { return t < 1e-3L ? 1 - t * t * ref_d(t) : (t / 2) * std::cos(t / 2) / std::sin(t / 2); }

TEST(LieCoefficients, BothSidesOfEverySwitch) {
  const CoeffCase cases[] = {
      {"sinc", lie::coeff::sinc<double>, ref_sinc}, {"b", lie::coeff::b<double>, ref_b},
      {"c", lie::coeff::c<double>, ref_c},          {"e", lie::coeff::e<double>, ref_e},
      {"d", lie::coeff::d<double>, ref_d},          {"half_cot", lie::coeff::half_cot<double>, ref_half_cot},
      {"q2", lie::coeff::q2<double>, ref_q2},       {"q3", lie::coeff::q3<double>, ref_q3}};
  std::vector<double> ts = {0.0, kPi, std::nextafter(kPi, 0.0), 1e-300, 1e-20, 1e-8};
  // Switch points (half-angle ones included: b and q2 use sinc/c at t/2, d uses e at t/2).
  for (double s : {lie::coeff::kSincSwitch, 2 * lie::coeff::kSincSwitch, lie::coeff::kCubicSwitch,
                   2 * lie::coeff::kCubicSwitch, lie::coeff::kQ3Switch}) {
    ts.push_back(s);
    for (int k = 1; k <= 15; ++k) {
      ts.push_back(s * (1 - std::pow(10.0, -k)));
      ts.push_back(s * (1 + std::pow(10.0, -k)));
    }
    ts.push_back(std::nextafter(s, 0.0));
  }
  std::mt19937_64 g(7);
  std::uniform_real_distribution<double> u(0, kPi);
  for (int i = 0; i < kSamples; ++i) ts.push_back(i % 2 ? u(g) : log_uniform(g, 1e-12, kPi));
  for (const auto& cs : cases) {
    Worst w(std::string("coefficient ") + cs.name + " on [0, pi], relative");
    for (double t : ts) {
      const double v = cs.fn(t);
      const LD r = cs.ref(t);
      const double e = static_cast<double>(std::abs(v - r) / std::abs(r));
      w.add(e);
      ASSERT_LT(e, 2e-14) << cs.name << "(" << t << ") = " << v << " ref " << static_cast<double>(r);
      ASSERT_EQ(cs.fn(-t), v) << cs.name << " is even";
    }
  }
}

// ---------------------------------------------------------------------------------------------------------------
// SO(2) and SO(3) conventions that the typed suite does not pin down.
// ---------------------------------------------------------------------------------------------------------------
TEST(LieConventions, So2LogPrincipalValue) {
  Eigen::Matrix2d R = -Eigen::Matrix2d::Identity();
  R(1, 0) = -0.0;  // atan2 would give -pi
  EXPECT_EQ(so2::log(R), kPi);
  R(1, 0) = 0.0;
  EXPECT_EQ(so2::log(R), kPi);
  EXPECT_GT(so2::log(so2::exp(kPi)), 3.14);
  EXPECT_LT(so2::log(so2::exp(-kPi + 1e-9)), -3.14);
}

TEST(LieConventions, So3LogSignNearPi) {
  // Slightly below pi the sign follows the antisymmetric part, so log(exp(w)) = w on both sides of any axis.
  std::mt19937_64 g(3);
  for (int i = 0; i < 1000; ++i) {
    const Eigen::Vector3d w = (kPi - log_uniform(g, 1e-15, 1e-4)) * random_unit3(g);
    ASSERT_LT((so3::log(so3::exp(w)) - w).norm(), 1e-13 * kPi);
    ASSERT_LT((so3::log(so3::exp(Eigen::Vector3d(-w))) + w).norm(), 1e-13 * kPi);
  }
}

// ---------------------------------------------------------------------------------------------------------------
// S2
// ---------------------------------------------------------------------------------------------------------------
Eigen::Vector3d random_base(std::mt19937_64& g, int i) {
  std::uniform_real_distribution<double> u(0, 2 * kPi);
  switch (i % 4) {
    case 0: {  // near the south pole
      const double z = -1 + log_uniform(g, 1e-16, 1e-2), phi = u(g), s = std::sqrt((1 - z) * (1 + z));
      return Eigen::Vector3d(s * std::cos(phi), s * std::sin(phi), z);
    }
    case 1: {  // near the north pole
      const double z = 1 - log_uniform(g, 1e-16, 1e-2), phi = u(g), s = std::sqrt((1 - z) * (1 + z));
      return Eigen::Vector3d(s * std::cos(phi), s * std::sin(phi), z);
    }
    default:
      return random_unit3(g);
  }
}

TEST(S2, TangentBasisOrthonormalAndTangent) {
  std::mt19937_64 g(11);
  Worst w("S2 basis: |R_b^T R_b - I|, |R_b e_z - b|, axis");
  std::vector<Eigen::Vector3d> bases = {Eigen::Vector3d::UnitZ(), -Eigen::Vector3d::UnitZ(), Eigen::Vector3d::UnitX(),
                                        -Eigen::Vector3d::UnitY()};
  for (int i = 0; i < kSamples; ++i) bases.push_back(random_base(g, i));
  for (const auto& b : bases) {
    const Eigen::Matrix3d R = s2::base_rotation(b);
    const Eigen::Matrix<double, 3, 2> E = s2::tangent_basis(b);
    double e = max_abs_diff(R.transpose() * R, Eigen::Matrix3d::Identity());
    e = std::max(e, std::abs(R.determinant() - 1));
    e = std::max(e, max_abs_diff(R.col(2), b));
    e = std::max(e, max_abs_diff(E, R.leftCols<2>()));
    e = std::max(e, std::abs(E.col(0).dot(b)) + std::abs(E.col(1).dot(b)));
    // Minimal rotation: it fixes the axis e_z x b.
    const Eigen::Vector3d axis = Eigen::Vector3d::UnitZ().cross(b);
    if (axis.norm() > 1e-12) e = std::max(e, max_abs_diff(R * axis, axis) / axis.norm());
    w.add(e);
    ASSERT_LT(e, 1e-14) << "b = " << b.transpose();
  }
  EXPECT_EQ(s2::base_rotation(Eigen::Vector3d(0, 0, -1)), Eigen::Vector3d(1, -1, -1).asDiagonal().toDenseMatrix());
  EXPECT_EQ(s2::base_rotation(Eigen::Vector3d(0, 0, 1)), Eigen::Matrix3d::Identity());
}

TEST(S2, ExpLogRoundTrips) {
  std::mt19937_64 g(13);
  std::uniform_real_distribution<double> u(0, 1);
  // Absolute errors: a displacement below eps cannot be represented by the ambient point x near b.
  Worst w1("S2 log(exp(v, b), b) - v, max-abs"), w2("S2 exp(log(x, b), b) - x"), w3("S2 |exp(v, b)| - 1");
  for (int i = 0; i < kSamples; ++i) {
    const Eigen::Vector3d b = random_base(g, i);
    const double r = i % 3 == 0 ? log_uniform(g, 1e-300, 1e-6) : i % 3 == 1 ? (kPi - 0.01) * u(g) : kPi - log_uniform(g, 1e-2, 1);
    const double phi = 2 * kPi * u(g);
    const Eigen::Vector2d v(r * std::cos(phi), r * std::sin(phi));
    const Eigen::Vector3d x = s2::exp(v, b);
    const double e1 = max_abs_diff(s2::log(x, b), v);
    const Eigen::Vector3d y = random_base(g, i + 1);
    const double e2 = max_abs_diff(s2::exp(s2::log(y, b), b), y);
    const double e3 = std::abs(x.norm() - 1);
    w1.add(e1);
    w2.add(e2);
    w3.add(e3);
    ASSERT_LT(e1, 1e-13) << "b = " << b.transpose() << " v = " << v.transpose();
    ASSERT_LT(e2, 1e-13) << "b = " << b.transpose() << " y = " << y.transpose();
    ASSERT_LT(e3, 1e-15);
    // The geodesic distance from b is |v|.
    ASSERT_NEAR(std::atan2(x.cross(b).norm(), x.dot(b)), r, 1e-13);
  }
}

TEST(S2, AntipodeAndSpecialPoints) {
  for (const Eigen::Vector3d& b : {Eigen::Vector3d(Eigen::Vector3d::UnitZ()), Eigen::Vector3d(-Eigen::Vector3d::UnitZ()),
                                   Eigen::Vector3d(Eigen::Vector3d::UnitX()), Eigen::Vector3d(-Eigen::Vector3d::UnitY())}) {
    EXPECT_EQ(s2::log(Eigen::Vector3d(-b), b), Eigen::Vector2d(kPi, 0)) << b.transpose();
    EXPECT_EQ(s2::log(b, b), Eigen::Vector2d::Zero()) << b.transpose();
    EXPECT_TRUE(finite(s2::exp(Eigen::Vector2d(kPi, 0), b)));
    EXPECT_LT(max_abs_diff(s2::exp(Eigen::Vector2d(kPi, 0), b), -b), 1e-15);
    EXPECT_TRUE(finite(s2::exp_derivative(Eigen::Vector2d::Zero())));
  }
  // Slightly non-unit inputs: exp(v, b) still lands on the sphere.
  const Eigen::Vector3d b = Eigen::Vector3d(0.3, -0.4, 0.866).normalized() * (1 + 1e-7);
  EXPECT_LT(std::abs(s2::exp(Eigen::Vector2d(0.5, 0.2), b).norm() - 1), 1e-15);
}

// Bases a hair from the south pole, with subnormal x and y (found by the Python property test): R_b stays a rotation
// whose third column is b (the direction of (x, y) was computed from subnormals and was not unit).
TEST(S2, BaseRotationNearTheSouthPoleWithSubnormalComponents) {
  const double tiny = std::numeric_limits<double>::denorm_min();
  std::mt19937_64 g(23);
  std::uniform_real_distribution<double> u(-1, 1), e(-330, -150);
  std::vector<Eigen::Vector3d> bases = {{tiny, tiny, -1}, {-tiny, 2000 * tiny, -1}, {1e-160, -3e-170, -1}};
  for (int i = 0; i < 2000; ++i) bases.emplace_back(u(g) * std::pow(10.0, e(g)), u(g) * std::pow(10.0, e(g)), -1);
  for (const Eigen::Vector3d& b : bases) {
    const Eigen::Matrix3d R = s2::base_rotation(b);
    ASSERT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff(), 1e-14) << b.transpose();
    ASSERT_LT((R.col(2) - b.normalized()).cwiseAbs().maxCoeff(), 1e-15) << b.transpose();
    ASSERT_GT(R.determinant(), 0.0);
  }
}

TEST(S2, ExpDerivativeAgainstFiniteDifferences) {
  std::mt19937_64 g(17);
  std::uniform_real_distribution<double> u(0, 1);
  Worst w("S2 exp_derivative vs finite differences"), wl("S2 exp_derivative vs long double (near 0)");
  const LD h = 1e-6L;
  for (int i = 0; i < kSamples; ++i) {
    const double r = i % 3 == 0 ? log_uniform(g, 1e-300, 1e-6) : i % 3 == 1 ? kPi * u(g) : kPi - log_uniform(g, 1e-16, 1e-4);
    const double phi = 2 * kPi * u(g);
    const Eigen::Vector2d v(r * std::cos(phi), r * std::sin(phi));
    Eigen::Matrix<LD, 3, 2> fd;
    for (int k = 0; k < 2; ++k) {
      const Eigen::Matrix<LD, 2, 1> d = Eigen::Matrix<LD, 2, 1>::Unit(k) * h, vl = v.cast<LD>();
      fd.col(k) = (s2::exp(Eigen::Matrix<LD, 2, 1>(vl + d)) - s2::exp(Eigen::Matrix<LD, 2, 1>(vl - d))) / (2 * h);
    }
    const Eigen::Matrix<double, 3, 2> D = s2::exp_derivative(v);
    const double e = rel_err(D, fd, 1.0);
    const double el = rel_err(D, s2::exp_derivative(Eigen::Matrix<LD, 2, 1>(v.cast<LD>())));
    w.add(e);
    wl.add(el);
    ASSERT_LT(e, 1e-9) << v.transpose();
    ASSERT_LT(el, 1e-13) << v.transpose();
  }
}

TEST(S2, Validation) {
  EXPECT_TRUE(s2::is_valid(Eigen::Vector3d(0, 0, 1 + 1e-8)));
  EXPECT_FALSE(s2::is_valid(Eigen::Vector3d(0, 0, 1.1)));
  EXPECT_THROW(s2::validate(Eigen::Vector3d(0, 0, 1.1)), DomainError);
  EXPECT_THROW(s2::validate(Eigen::Vector3d(0, std::nan(""), 1)), DomainError);
  EXPECT_THROW(s2::validate(Eigen::Vector3d(0, INFINITY, 1)), DomainError);
  EXPECT_THROW(s2::validate(Eigen::Vector3d(0, 0, 0)), DomainError);
  EXPECT_NO_THROW(s2::validate(Eigen::Vector3d(0.6, 0.8, 0)));
}

}  // namespace
