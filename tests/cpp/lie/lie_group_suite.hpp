#pragma once
// The typed suite every group struct of liesvf/lie (group_base.hpp) runs: round trips, Exp against the matrix
// exponential of hat(xi) (Eigen's expm, long double), hat/vee/Ad/inverse/compose, every Jacobian against central
// finite differences in long double, the hard bands against the long double instantiation of the same
// templates, exact 0 and pi, validation. test_lie_<group>.cpp instantiates it for one group each, so the four
// compile side by side (one file for all four was the build's longest compile, ~2 min alone at its end).
#include <unsupported/Eigen/MatrixFunctions>

#include "lie_test_helpers.hpp"

namespace {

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
TYPED_TEST_SUITE_P(LieGroup);

// exp(log(X)) = X for random poses; log(exp(xi)) = xi for xi inside the chart (angle < pi). Within ~1e-12 of
// pi the sign of the axis is below the rounding of X itself (sin(angle) ~ eps): there only the angle is compared.
TYPED_TEST_P(LieGroup, RoundTrips) {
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
TYPED_TEST_P(LieGroup, ExpIsMatrixExponential) {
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
TYPED_TEST_P(LieGroup, HatVeeAdjointInverseCompose) {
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
TYPED_TEST_P(LieGroup, JacobiansAgainstFiniteDifferences) {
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
TYPED_TEST_P(LieGroup, HardBandsAgainstLongDouble) {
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
TYPED_TEST_P(LieGroup, ExactZeroAndPi) {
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
TYPED_TEST_P(LieGroup, Validation) {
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

REGISTER_TYPED_TEST_SUITE_P(LieGroup, RoundTrips, ExpIsMatrixExponential, HatVeeAdjointInverseCompose,
                            JacobiansAgainstFiniteDifferences, HardBandsAgainstLongDouble, ExactZeroAndPi, Validation);

}  // namespace
