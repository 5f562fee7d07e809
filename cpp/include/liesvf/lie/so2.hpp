#pragma once
// SO(2): planar rotations. Pose: 2x2 rotation matrix; tangent: the angle theta (a scalar). docs/conventions.md.
// hat(t) = [[0, -t], [t, 0]]; Exp(t) = [[cos t, -sin t], [sin t, cos t]]; Log in (-pi, pi] (atan2, +pi at pi).
// SO(2) is abelian: Ad = 1 and every Jacobian is 1 (they exist so generic code can treat all groups alike).
// Header-only, templated on the scalar, no allocation. The free tangent API is scalar (theta); lie::SO2 holds
// the same maps on 1 x 1 tangents and Jacobians, so that generic code treats SO(2) like the other groups.
#include "liesvf/lie/group_base.hpp"

namespace liesvf {
namespace so2 {

using lie::Mat2, lie::Vec2;

template <class S = double>
inline Mat2<S> exp(S theta) noexcept {
  const S c = std::cos(theta), s = std::sin(theta);
  Mat2<S> R;
  R << c, -s, s, c;
  return R;
}

/// atan2(R10, R00) in (-pi, pi]; -pi (from R10 = -0) is mapped to +pi.
template <class Derived>
inline typename Derived::Scalar log(const Eigen::MatrixBase<Derived>& R) noexcept {
  using S = typename Derived::Scalar;
  static_assert(Derived::RowsAtCompileTime == 2 && Derived::ColsAtCompileTime == 2, "so2::log needs 2x2");
  const S t = std::atan2(R(1, 0), R(0, 0));
  return t == -lie::pi<S>() ? lie::pi<S>() : t;
}

template <class S = double>
inline Mat2<S> hat(S theta) noexcept {
  Mat2<S> W;
  W << S(0), -theta, theta, S(0);
  return W;
}

/// Inverse of hat on the antisymmetric part: (M10 - M01) / 2.
template <class Derived>
inline typename Derived::Scalar vee(const Eigen::MatrixBase<Derived>& M) noexcept {
  static_assert(Derived::RowsAtCompileTime == 2 && Derived::ColsAtCompileTime == 2, "so2::vee needs 2x2");
  return (M(1, 0) - M(0, 1)) / 2;
}

template <class Derived>
inline typename Derived::Scalar adjoint(const Eigen::MatrixBase<Derived>& /*R*/) noexcept {
  return typename Derived::Scalar(1);
}
// Every Jacobian of an abelian group is the identity.
template <class S> inline S left_jacobian(S /*theta*/) noexcept { return S(1); }
template <class S> inline S right_jacobian(S /*theta*/) noexcept { return S(1); }
template <class S> inline S left_jacobian_inv(S /*theta*/) noexcept { return S(1); }
template <class S> inline S right_jacobian_inv(S /*theta*/) noexcept { return S(1); }

}  // namespace so2

namespace lie {

struct SO2 : GroupBase<SO2, 2, false> {
  static constexpr const char *kName = "SO2", *kWhat = "SO(2) rotation", *kTangentName = "theta",
                              *kPoseName = "R", *kTangentLayout = "theta";

  template <class D>
  static Pose<typename D::Scalar> exp(const Eigen::MatrixBase<D>& x) noexcept {
    return so2::exp(typename D::Scalar(x(0)));
  }
  template <class D>
  static Tangent<typename D::Scalar> log(const Eigen::MatrixBase<D>& R) noexcept {
    return Tangent<typename D::Scalar>::Constant(so2::log(R));
  }
  template <class D>
  static Pose<typename D::Scalar> hat(const Eigen::MatrixBase<D>& x) noexcept {
    return so2::hat(typename D::Scalar(x(0)));
  }
  template <class D>
  static Tangent<typename D::Scalar> vee(const Eigen::MatrixBase<D>& M) noexcept {
    return Tangent<typename D::Scalar>::Constant(so2::vee(M));
  }
  template <class D>
  static Jacobian<typename D::Scalar> adjoint(const Eigen::MatrixBase<D>& R) noexcept {
    return Jacobian<typename D::Scalar>::Constant(so2::adjoint(R));
  }
  template <class D>
  static Jacobian<typename D::Scalar> left_jacobian(const Eigen::MatrixBase<D>& x) noexcept {
    return Jacobian<typename D::Scalar>::Constant(so2::left_jacobian(typename D::Scalar(x(0))));
  }
  template <class D>
  static Jacobian<typename D::Scalar> left_jacobian_inv(const Eigen::MatrixBase<D>& x) noexcept {
    return Jacobian<typename D::Scalar>::Constant(so2::left_jacobian_inv(typename D::Scalar(x(0))));
  }
};

}  // namespace lie

namespace so2 {
LIESVF_LIE_POSE_FUNCTIONS(lie::SO2)
}  // namespace so2
}  // namespace liesvf
