#pragma once
// SE(3): rigid motions. Pose: 4x4 homogeneous [[R, p], [0, 1]]; tangent xi = [v; w] (LINEAR FIRST, as KDL,
// Pinocchio and manif). docs/conventions.md.
//   hat(xi) = [[ [w]x, v ], [0, 0]];   Exp(xi) = (Exp_SO3(w), J_l^SO3(w) v)
//   J_l(xi) = [[J, Q(v, w)], [0, J]],  J = J_l^SO3(w);   J_r(xi) = J_l(-xi)
//   J_l^-1  = [[J^-1, -J^-1 Q J^-1], [0, J^-1]]
//   Ad(H)   = [[R, [p]x R], [0, R]]  (body twist -> spatial twist: hat(Ad xi) = H hat(xi) H^-1)
// Q is Barfoot's (State Estimation for Robotics, eq. 7.86), with V = [v]x, W = [w]x, t = |w|:
//   Q = V/2 + c1 (WV + VW + WVW) + c2 (WWV + VWW - 3 WVW) + c3 (WVWW + WWVW)
//   c1 = (t - sin t)/t^3,  c2 = (t^2 + 2 cos t - 2)/(2 t^4),  c3 = (2t - 3 sin t + t cos t)/(2 t^5)
// (lie::coeff::c, q2, q3; q3 cancels badly and is summed as a series up to t = 2).
// Log: w = so3::log(R) (principal value, angle in [0, pi]), v = J_l^SO3(w)^-1 p.
// Header-only, templated on the scalar, no allocation. The maps are lie::SE3's; se3::f(x) is lie::SE3::f(x).
#include "liesvf/lie/so3.hpp"

namespace liesvf {
namespace se3 {

using lie::Mat4, lie::Mat6, lie::Vec6, lie::Mat3, lie::Vec3;

namespace detail {
/// Barfoot's Q(v, w): the top-right block of the SE(3) left Jacobian.
template <class S>
inline Mat3<S> Q(const Vec3<S>& v, const Vec3<S>& w) noexcept {
  const S t = w.norm();
  const Mat3<S> V = lie::skew3(v), W = lie::skew3(w);
  const Mat3<S> WV = W * V, VW = V * W, WVW = WV * W;
  return V / 2 + lie::coeff::c(t) * (WV + VW + WVW) + lie::coeff::q2(t) * (W * WV + VW * W - 3 * WVW) +
         lie::coeff::q3(t) * (WVW * W + W * WVW);
}
}  // namespace detail

}  // namespace se3

namespace lie {

struct SE3 : GroupBase<SE3, 3, true> {
  static constexpr const char *kName = "SE3", *kWhat = "SE(3) pose", *kTangentName = "xi", *kPoseName = "H",
                              *kTangentLayout = "[v; omega]";

  /// [[A, B], [0, A]]: the form of J_l, J_l^-1 and Ad.
  template <class S>
  static Jacobian<S> upper_block(const Eigen::Matrix<S, 3, 3>& A, const Eigen::Matrix<S, 3, 3>& B) noexcept {
    Jacobian<S> M = Jacobian<S>::Zero();
    M.template topLeftCorner<3, 3>() = A;
    M.template bottomRightCorner<3, 3>() = A;
    M.template topRightCorner<3, 3>() = B;
    return M;
  }

  template <class Derived>
  static Pose<typename Derived::Scalar> hat(const Eigen::MatrixBase<Derived>& xi) noexcept {
    static_assert(Derived::SizeAtCompileTime == 6, "se3::hat needs a 6-vector");
    using S = typename Derived::Scalar;
    Pose<S> X = Pose<S>::Zero();
    X.template topLeftCorner<3, 3>() = skew3(xi.template tail<3>());
    X.template topRightCorner<3, 1>() = xi.template head<3>();
    return X;
  }

  /// Inverse of hat: [translation column; vee of the antisymmetric part of the 3x3 block].
  template <class Derived>
  static Tangent<typename Derived::Scalar> vee(const Eigen::MatrixBase<Derived>& X) noexcept {
    static_assert(Derived::RowsAtCompileTime == 4 && Derived::ColsAtCompileTime == 4, "se3::vee needs 4x4");
    using S = typename Derived::Scalar;
    Tangent<S> xi;
    xi << X.template topRightCorner<3, 1>(), SO3::vee(X.template topLeftCorner<3, 3>());
    return xi;
  }

  template <class Derived>
  static Pose<typename Derived::Scalar> exp(const Eigen::MatrixBase<Derived>& xi) noexcept {
    static_assert(Derived::SizeAtCompileTime == 6, "se3::exp needs a 6-vector");
    using S = typename Derived::Scalar;
    const Point<S> v = xi.template head<3>(), w = xi.template tail<3>();
    Pose<S> H = Pose<S>::Identity();
    H.template topLeftCorner<3, 3>() = SO3::exp(w);
    H.template topRightCorner<3, 1>() = SO3::left_jacobian(w) * v;
    return H;
  }

  template <class Derived>
  static Tangent<typename Derived::Scalar> log(const Eigen::MatrixBase<Derived>& H) noexcept {
    static_assert(Derived::RowsAtCompileTime == 4 && Derived::ColsAtCompileTime == 4, "se3::log needs 4x4");
    using S = typename Derived::Scalar;
    const Point<S> w = SO3::log(H.template topLeftCorner<3, 3>());
    Tangent<S> xi;
    xi << SO3::left_jacobian_inv(w) * H.template topRightCorner<3, 1>(), w;
    return xi;
  }

  template <class Derived>
  static Jacobian<typename Derived::Scalar> left_jacobian(const Eigen::MatrixBase<Derived>& xi) noexcept {
    static_assert(Derived::SizeAtCompileTime == 6, "se3::left_jacobian needs a 6-vector");
    using S = typename Derived::Scalar;
    const Point<S> v = xi.template head<3>(), w = xi.template tail<3>();
    return upper_block(SO3::left_jacobian(w), se3::detail::Q(v, w));
  }

  template <class Derived>
  static Jacobian<typename Derived::Scalar> left_jacobian_inv(const Eigen::MatrixBase<Derived>& xi) noexcept {
    static_assert(Derived::SizeAtCompileTime == 6, "se3::left_jacobian_inv needs a 6-vector");
    using S = typename Derived::Scalar;
    const Point<S> v = xi.template head<3>(), w = xi.template tail<3>();
    const SO3::Jacobian<S> Ji = SO3::left_jacobian_inv(w);
    return upper_block(Ji, SO3::Jacobian<S>(-(Ji * se3::detail::Q(v, w) * Ji)));
  }

  /// Ad(H) = [[R, [p]x R], [0, R]].
  template <class Derived>
  static Jacobian<typename Derived::Scalar> adjoint(const Eigen::MatrixBase<Derived>& H) noexcept {
    static_assert(Derived::RowsAtCompileTime == 4 && Derived::ColsAtCompileTime == 4, "se3::adjoint needs 4x4");
    using S = typename Derived::Scalar;
    const SO3::Pose<S> R = H.template topLeftCorner<3, 3>();
    const Point<S> p = H.template topRightCorner<3, 1>();
    return upper_block(R, SO3::Pose<S>(skew3(p) * R));
  }
};

}  // namespace lie

namespace se3 {
LIESVF_LIE_TANGENT_FUNCTIONS(lie::SE3)
LIESVF_LIE_POSE_FUNCTIONS(lie::SE3)
}  // namespace se3
}  // namespace liesvf
