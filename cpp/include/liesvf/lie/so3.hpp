#pragma once
// SO(3): 3-D rotations. Pose: 3x3 rotation matrix; tangent: omega (3), hat(w) = [w]x. docs/conventions.md.
//   Exp(w)   = I + sinc(t) W + b(t) W^2,            t = |w|, W = [w]x
//   J_l(w)   = I + b(t) W + c(t) W^2,     J_r(w) = J_l(-w)
//   J_l^-1   = I - W/2 + d(t) W^2,        d = 1/t^2 - cot(t/2)/(2t)
//   Ad(R)    = R,                         J_l = R J_r
// with b = (1 - cos t)/t^2, c = (t - sin t)/t^3 (lie::coeff). Exp(w + d) ~= Exp(w) Exp(J_r d) ~= Exp(J_l d) Exp(w).
// Log: angle from atan2(|asym|, (tr R - 1)/2) in [0, pi]; for angle <= pi/2 the vector comes from the
// antisymmetric part (R - R^T)/2 = sin t [n]x, for angle > pi/2 the axis comes from the symmetric part
// (R + R^T)/2 - cos t I = (1 - cos t) n n^T and its sign from the antisymmetric part; when that part is exactly
// zero (angle exactly pi) the sign makes the largest-magnitude component of n positive (first one on ties).
// Header-only, templated on the scalar, no allocation. The maps are lie::SO3's; so3::f(x) is lie::SO3::f(x).
#include "liesvf/lie/group_base.hpp"

namespace liesvf {
namespace lie {

struct SO3 : GroupBase<SO3, 3, false> {
  static constexpr const char *kName = "SO3", *kWhat = "SO(3) rotation", *kTangentName = "omega",
                              *kPoseName = "R", *kTangentLayout = "omega";

  template <class Derived>
  static Pose<typename Derived::Scalar> hat(const Eigen::MatrixBase<Derived>& w) noexcept {
    return skew3(w);
  }

  /// I + a W + b W^2 with W = [v]x: the form of Exp, J_l and J_l^-1 (torch: _so3_poly).
  template <class S>
  static Pose<S> poly(const Tangent<S>& v, S a, S b) noexcept {
    const Pose<S> W = skew3(v);
    return Pose<S>::Identity() + a * W + b * (W * W);
  }

  /// Inverse of hat on the antisymmetric part of M: ((M21 - M12)/2, (M02 - M20)/2, (M10 - M01)/2).
  template <class Derived>
  static Tangent<typename Derived::Scalar> vee(const Eigen::MatrixBase<Derived>& M) noexcept {
    static_assert(Derived::RowsAtCompileTime == 3 && Derived::ColsAtCompileTime == 3, "so3::vee needs 3x3");
    using S = typename Derived::Scalar;
    return Tangent<S>((M(2, 1) - M(1, 2)) / 2, (M(0, 2) - M(2, 0)) / 2, (M(1, 0) - M(0, 1)) / 2);
  }

  template <class Derived>
  static Pose<typename Derived::Scalar> exp(const Eigen::MatrixBase<Derived>& w) noexcept {
    static_assert(Derived::SizeAtCompileTime == 3, "so3::exp needs a 3-vector");
    using S = typename Derived::Scalar;
    const Tangent<S> v = w;
    const S t = v.norm();  // underflows to 0 only where the W^2 term is below underflow too
    return poly(v, coeff::sinc(t), coeff::b(t));
  }

  template <class Derived>
  static Tangent<typename Derived::Scalar> log(const Eigen::MatrixBase<Derived>& R) noexcept {
    static_assert(Derived::RowsAtCompileTime == 3 && Derived::ColsAtCompileTime == 3, "so3::log needs 3x3");
    using S = typename Derived::Scalar;
    const Tangent<S> a = vee(R);  // sin t n
    const S s = safe_norm(a);
    const S c = (R.trace() - S(1)) / 2;
    const S t = std::atan2(s, c);
    if (c >= S(0)) {
      // Angle <= pi/2: the antisymmetric part is well conditioned; t/s is accurate down to s -> 0.
      if (s == S(0)) return Tangent<S>::Zero();
      return a * (t / s);
    }
    // Angle > pi/2: axis from the symmetric part, whose largest diagonal entry of (1 - c) n n^T is >= (1 - c)/3.
    Pose<S> M = (R + R.transpose()) / 2;
    M.diagonal().array() -= c;
    int i = 0;
    M.diagonal().maxCoeff(&i);
    Tangent<S> n = M.col(i);
    n /= n.norm();
    const S dot = n.dot(a);
    if (dot < S(0)) {
      n = -n;
    } else if (dot == S(0)) {
      int k = 0;
      n.cwiseAbs().maxCoeff(&k);  // first index on ties
      if (n(k) < S(0)) n = -n;
    }
    return t * n;
  }

  template <class Derived>
  static Jacobian<typename Derived::Scalar> left_jacobian(const Eigen::MatrixBase<Derived>& w) noexcept {
    static_assert(Derived::SizeAtCompileTime == 3, "so3::left_jacobian needs a 3-vector");
    using S = typename Derived::Scalar;
    const Tangent<S> v = w;
    const S t = v.norm();
    return poly(v, coeff::b(t), coeff::c(t));
  }

  template <class Derived>
  static Jacobian<typename Derived::Scalar> left_jacobian_inv(const Eigen::MatrixBase<Derived>& w) noexcept {
    static_assert(Derived::SizeAtCompileTime == 3, "so3::left_jacobian_inv needs a 3-vector");
    using S = typename Derived::Scalar;
    const Tangent<S> v = w;
    const S t = v.norm();
    return poly(v, S(-0.5), coeff::d(t));  // -0.5 W is exactly -(W / 2)
  }

  /// Ad(R) = R: hat(R w) = R hat(w) R^T.
  template <class Derived>
  static Jacobian<typename Derived::Scalar> adjoint(const Eigen::MatrixBase<Derived>& R) noexcept {
    return R;
  }
};

}  // namespace lie

namespace so3 {

using lie::Mat3, lie::Vec3;

LIESVF_LIE_TANGENT_FUNCTIONS(lie::SO3)
LIESVF_LIE_POSE_FUNCTIONS(lie::SO3)

}  // namespace so3
}  // namespace liesvf
