#pragma once
// SE(2): planar rigid motions. Pose: 3x3 homogeneous [[R, p], [0, 0, 1]]; tangent xi = [v_x, v_y, omega].
// docs/conventions.md.
//   hat(xi) = [[0, -w, v_x], [w, 0, v_y], [0, 0, 0]];  Exp(xi) = (R(w), V(w) v)
//   V(w)    = [[sinc w, -w b], [w b, sinc w]],  V^-1 = [[hc, w/2], [-w/2, hc]],  hc = (w/2) cot(w/2)
//   J_l(xi) = [[V, q], [0, 1]],  q = [[w c, b], [-b, w c]] v;   J_r(xi) = J_l(-xi)
//   J_l^-1  = [[V^-1, -V^-1 q], [0, 1]]
//   Ad(H)   = [[R, (p_y, -p_x)^T], [0, 1]]
// with b = (1 - cos w)/w^2, c = (w - sin w)/w^3 (lie::coeff). Log: omega = so2::log(R) in (-pi, pi], v = V^-1 p.
// Header-only, templated on the scalar, no allocation. The maps are lie::SE2's; se2::f(x) is lie::SE2::f(x).
#include "liesvf/lie/so2.hpp"

namespace liesvf {
namespace se2 {

using lie::Mat3, lie::Vec3, lie::Mat2, lie::Vec2;

namespace detail {
template <class S>
inline Mat2<S> V(S w) noexcept {
  const S a = lie::coeff::sinc(w), wb = w * lie::coeff::b(w);
  Mat2<S> M;
  M << a, -wb, wb, a;
  return M;
}
template <class S>
inline Mat2<S> V_inv(S w) noexcept {
  const S h = lie::coeff::half_cot(w);
  Mat2<S> M;
  M << h, w / 2, -w / 2, h;
  return M;
}
/// The translation column of J_l: d(V(w) v)/dw expressed in the left-trivialised frame.
template <class S>
inline Vec2<S> q(S vx, S vy, S w) noexcept {
  const S wc = w * lie::coeff::c(w), b = lie::coeff::b(w);
  return Vec2<S>(wc * vx + b * vy, -b * vx + wc * vy);
}
}  // namespace detail

}  // namespace se2

namespace lie {

struct SE2 : GroupBase<SE2, 2, true> {
  static constexpr const char *kName = "SE2", *kWhat = "SE(2) pose", *kTangentName = "xi", *kPoseName = "H",
                              *kTangentLayout = "[v_x, v_y, omega]";

  template <class Derived>
  static Pose<typename Derived::Scalar> hat(const Eigen::MatrixBase<Derived>& xi) noexcept {
    static_assert(Derived::SizeAtCompileTime == 3, "se2::hat needs a 3-vector");
    using S = typename Derived::Scalar;
    Pose<S> X;
    X << S(0), -xi(2), xi(0), xi(2), S(0), xi(1), S(0), S(0), S(0);
    return X;
  }

  /// Inverse of hat: translation column and the antisymmetric part of the 2x2 block.
  template <class Derived>
  static Tangent<typename Derived::Scalar> vee(const Eigen::MatrixBase<Derived>& X) noexcept {
    static_assert(Derived::RowsAtCompileTime == 3 && Derived::ColsAtCompileTime == 3, "se2::vee needs 3x3");
    using S = typename Derived::Scalar;
    return Tangent<S>(X(0, 2), X(1, 2), (X(1, 0) - X(0, 1)) / 2);
  }

  template <class Derived>
  static Pose<typename Derived::Scalar> exp(const Eigen::MatrixBase<Derived>& xi) noexcept {
    static_assert(Derived::SizeAtCompileTime == 3, "se2::exp needs a 3-vector");
    using S = typename Derived::Scalar;
    const S w = xi(2);
    Pose<S> H = Pose<S>::Identity();
    H.template topLeftCorner<2, 2>() = so2::exp(w);
    H.template topRightCorner<2, 1>() = se2::detail::V(w) * Point<S>(xi(0), xi(1));
    return H;
  }

  template <class Derived>
  static Tangent<typename Derived::Scalar> log(const Eigen::MatrixBase<Derived>& H) noexcept {
    static_assert(Derived::RowsAtCompileTime == 3 && Derived::ColsAtCompileTime == 3, "se2::log needs 3x3");
    using S = typename Derived::Scalar;
    const S w = so2::log(H.template topLeftCorner<2, 2>());
    const Point<S> v = se2::detail::V_inv(w) * Point<S>(H(0, 2), H(1, 2));
    return Tangent<S>(v(0), v(1), w);
  }

  template <class Derived>
  static Jacobian<typename Derived::Scalar> left_jacobian(const Eigen::MatrixBase<Derived>& xi) noexcept {
    static_assert(Derived::SizeAtCompileTime == 3, "se2::left_jacobian needs a 3-vector");
    using S = typename Derived::Scalar;
    Jacobian<S> J = Jacobian<S>::Identity();
    J.template topLeftCorner<2, 2>() = se2::detail::V(S(xi(2)));
    J.template topRightCorner<2, 1>() = se2::detail::q(S(xi(0)), S(xi(1)), S(xi(2)));
    return J;
  }

  template <class Derived>
  static Jacobian<typename Derived::Scalar> left_jacobian_inv(const Eigen::MatrixBase<Derived>& xi) noexcept {
    static_assert(Derived::SizeAtCompileTime == 3, "se2::left_jacobian_inv needs a 3-vector");
    using S = typename Derived::Scalar;
    const Eigen::Matrix<S, 2, 2> Vi = se2::detail::V_inv(S(xi(2)));
    Jacobian<S> J = Jacobian<S>::Identity();
    J.template topLeftCorner<2, 2>() = Vi;
    J.template topRightCorner<2, 1>() = -(Vi * se2::detail::q(S(xi(0)), S(xi(1)), S(xi(2))));
    return J;
  }

  /// Ad(H) = [[R, (p_y, -p_x)^T], [0, 1]]: hat(Ad(H) xi) = H hat(xi) H^-1.
  template <class Derived>
  static Jacobian<typename Derived::Scalar> adjoint(const Eigen::MatrixBase<Derived>& H) noexcept {
    static_assert(Derived::RowsAtCompileTime == 3 && Derived::ColsAtCompileTime == 3, "se2::adjoint needs 3x3");
    using S = typename Derived::Scalar;
    Jacobian<S> A = Jacobian<S>::Identity();
    A.template topLeftCorner<2, 2>() = H.template topLeftCorner<2, 2>();
    A(0, 2) = H(1, 2);
    A(1, 2) = -H(0, 2);
    return A;
  }
};

}  // namespace lie

namespace se2 {
LIESVF_LIE_TANGENT_FUNCTIONS(lie::SE2)
LIESVF_LIE_POSE_FUNCTIONS(lie::SE2)
}  // namespace se2
}  // namespace liesvf
