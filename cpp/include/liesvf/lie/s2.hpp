#pragma once
// S2: the unit sphere (not a group). Points: unit 3-vectors; tangent coordinates at a base point b: 2-vectors in
// the basis (e1(b), e2(b)) = the first two columns of R_b. docs/conventions.md.
//   R_b: the minimal rotation taking e_z to b (about e_z x b); at the south pole exactly, diag(1, -1, -1).
//   E(v) = [sinc|v| v; cos|v|]           (exp at the north pole; exp_derivative is dE/dv, 3x2)
//   exp(v, b) = R_b E(v) = cos|v| b + sinc|v| (v1 e1 + v2 e2)
//   log(x, b) = its inverse with |v| in [0, pi]; at the antipode (x = -b exactly) it returns (pi, 0).
// Argument order (tangent or point first, base last) is the one of liesvf.lie.S2 and liesvf.lie.torch.
// Base points are normalised before use (so a slightly non-unit b still gives an orthonormal R_b and a unit
// exp); log(x, b) only uses the direction of x. Validation (is_valid/validate) accepts ||b| - 1| <= tol.
// Header-only, templated on the scalar, no allocation.
#include <algorithm>
#include <cmath>
#include <limits>

#include "liesvf/lie/common.hpp"

namespace liesvf {
namespace s2 {

using lie::Mat3, lie::Mat32, lie::Vec3, lie::Vec2;

/// R_b. With b = (x, y, z) unit: R_b = I + [u]x + [u]x^2 / (1 + z), u = e_z x b. For z < 0 the 1/(1+z) terms
/// are rewritten with (x^2 + y^2) = (1 - z)(1 + z) so that nothing is divided by the vanishing 1 + z.
template <class Derived>
inline Mat3<typename Derived::Scalar> base_rotation(const Eigen::MatrixBase<Derived>& b_in) noexcept {
  static_assert(Derived::SizeAtCompileTime == 3, "s2::base_rotation needs a 3-vector");
  using S = typename Derived::Scalar;
  const Vec3<S> b = Vec3<S>(b_in) / b_in.norm();
  const S x = b(0), y = b(1), z = b(2);
  S r00, r01, r11;
  if (z >= S(0)) {
    const S k = S(1) / (S(1) + z);
    r00 = S(1) - k * x * x;
    r01 = -k * x * y;
    r11 = S(1) - k * y * y;
  } else {
    const S big = std::max(std::abs(x), std::abs(y));
    if (big == S(0)) return Vec3<S>(S(1), S(-1), S(-1)).asDiagonal();
    // The direction (cx, cy) of (x, y). A hair from the south pole x and y can be subnormal, where x / hypot(x, y)
    // keeps a bit or two of precision and (cx, cy) was not unit: there (x, y) is scaled by its larger component
    // first. Elsewhere the plain quotient (the same numbers as before that case was handled).
    const bool tiny = big < std::numeric_limits<S>::min() / std::numeric_limits<S>::epsilon();
    const S ux = tiny ? x / big : x, uy = tiny ? y / big : y, s = std::hypot(ux, uy);
    const S cx = ux / s, cy = uy / s, m = S(1) - z;  // x^2/(1+z) = cx^2 (1 - z)
    r00 = S(1) - m * cx * cx;
    r01 = -m * cx * cy;
    r11 = S(1) - m * cy * cy;
  }
  Mat3<S> R;
  R << r00, r01, x, r01, r11, y, -x, -y, z;
  return R;
}

/// (e1(b), e2(b)): the first two columns of R_b, an orthonormal basis of the tangent plane at b.
template <class Derived>
inline Mat32<typename Derived::Scalar> tangent_basis(const Eigen::MatrixBase<Derived>& b) noexcept {
  return base_rotation(b).template leftCols<2>();
}

/// E(v) = [sinc|v| v; cos|v|] (exp at the north pole).
template <class Derived>
inline Vec3<typename Derived::Scalar> exp(const Eigen::MatrixBase<Derived>& v) noexcept {
  static_assert(Derived::SizeAtCompileTime == 2, "s2::exp needs a 2-vector");
  using S = typename Derived::Scalar;
  const S r = v.norm();
  const S a = lie::coeff::sinc(r);
  return Vec3<S>(a * v(0), a * v(1), std::cos(r));
}

/// dE/dv (3x2) = [[sinc(r) I - e(r) v v^T], [-sinc(r) v^T]], r = |v|, e(r) = (sin r - r cos r)/r^3.
template <class Derived>
inline Mat32<typename Derived::Scalar> exp_derivative(const Eigen::MatrixBase<Derived>& v_in) noexcept {
  static_assert(Derived::SizeAtCompileTime == 2, "s2::exp_derivative needs a 2-vector");
  using S = typename Derived::Scalar;
  const Vec2<S> v = v_in;
  const S r = v.norm();
  const S a = lie::coeff::sinc(r), e = lie::coeff::e(r);
  Mat32<S> D;
  D.template topRows<2>() = a * Eigen::Matrix<S, 2, 2>::Identity() - e * (v * v.transpose());
  D.row(2) = -a * v.transpose();
  return D;
}

/// Inverse of exp at the north pole: v with |v| in [0, pi]; (pi, 0) at the south pole exactly.
template <class Derived>
inline Vec2<typename Derived::Scalar> log(const Eigen::MatrixBase<Derived>& x) noexcept {
  static_assert(Derived::SizeAtCompileTime == 3, "s2::log needs a 3-vector");
  using S = typename Derived::Scalar;
  const Vec2<S> l(x(0), x(1));
  const S s = lie::safe_norm(l);
  if (s == S(0)) return x(2) >= S(0) ? Vec2<S>::Zero() : Vec2<S>(lie::pi<S>(), S(0));
  return l * (std::atan2(s, S(x(2))) / s);
}

/// exp at a base point: R_b E(v).
template <class DV, class DB>
inline Vec3<typename DV::Scalar> exp(const Eigen::MatrixBase<DV>& v, const Eigen::MatrixBase<DB>& base) noexcept {
  return base_rotation(base) * exp(v);
}

/// log at a base point: log(R_b^T x); exactly 0 at x = b (R_b^T b is e_z only to rounding, and a stable field's
/// target must be its exact equilibrium).
template <class DX, class DB>
inline Vec2<typename DX::Scalar> log(const Eigen::MatrixBase<DX>& x, const Eigen::MatrixBase<DB>& base) noexcept {
  using S = typename DX::Scalar;
  if (x == base) return Vec2<S>::Zero();
  return log(Vec3<S>(base_rotation(base).transpose() * x));
}

/// True if b is finite and ||b| - 1| <= tol.
template <class Derived>
inline bool is_valid(const Eigen::MatrixBase<Derived>& b, double tol = lie::kDefaultTolerance) noexcept {
  static_assert(Derived::SizeAtCompileTime == 3, "s2::is_valid needs a 3-vector");
  return lie::all_finite(b) && std::abs(static_cast<double>(b.norm()) - 1.0) <= tol;
}
/// Throws DomainError unless is_valid(b, tol).
template <class Derived>
inline void validate(const Eigen::MatrixBase<Derived>& b, double tol = lie::kDefaultTolerance,
                     const char* what = "S2 point") {
  lie::check_finite(b, what);
  const double err = std::abs(static_cast<double>(b.norm()) - 1.0);
  if (!(err <= tol)) throw DomainError(lie::detail::fmt_err(what, "not a unit vector (||x| - 1|)", err, tol));
}

}  // namespace s2

namespace lie {
/// S2's facts, as the group structs state theirs: tangent coordinates 2, points in R^3.
struct S2 {
  static constexpr const char *kName = "S2", *kWhat = "S2 point";
  static constexpr int kDof = 2, kAmbientDim = 3;
};
}  // namespace lie
}  // namespace liesvf
