// Tests of the Lie-group core (cpp/include/liesvf/lie) besides the typed suite of the four group structs
// (lie_group_suite.hpp, instantiated by test_lie_{so2,so3,se2,se3}.cpp): the scalar coefficients (where the Taylor
// branches live) against a generic high-order series written here from the general term and long double closed
// forms where those do not cancel; the log conventions at pi; S2. The worst error of every check is printed so
// that it shows in the test log.
#include "lie_test_helpers.hpp"

namespace {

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
