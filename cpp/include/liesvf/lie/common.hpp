#pragma once
// Shared pieces of the Lie-group core: the scalar coefficient functions of the closed forms (with their Taylor
// branches), validation helpers and small matrix utilities. Conventions: docs/conventions.md.
//
// Every coefficient function below is an even, entire function of the angle t on [0, pi] (the ones that have a
// pole, at 2 pi, are only used inside [0, pi]). The closed forms cancel catastrophically near t = 0, so each one
// switches to a series below a threshold chosen so that BOTH sides of the switch are accurate to ~1e-15
// relative in double: the series is summed far enough that its truncation error at the threshold is below
// 1e-19 (so the long double instantiation, which the tests use as a reference, is accurate there too), and the
// threshold is large enough that the closed form's cancellation error (~k eps / t^m) is ~1e-15 above it.
// Functions that do not cancel (b, d, half_cot, q2) are built from the protected ones instead of having their
// own series.
#include <Eigen/Core>
#include <Eigen/LU>  // determinant
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <string>
#include <type_traits>

#include "liesvf/errors.hpp"

namespace liesvf {
namespace lie {

/// Default tolerance of the validation helpers: max-abs of R^T R - I, |det R - 1|, ||b| - 1| (S2) and the
/// homogeneous bottom row. Loose enough for float32-converted rotations, tight enough to reject non-rotations.
constexpr double kDefaultTolerance = 1e-6;

/// The fixed-size Eigen types the group namespaces name (so3::Mat3<S>, se3::Vec6<S>, ...).
template <class S>
using Mat2 = Eigen::Matrix<S, 2, 2>;
template <class S>
using Mat3 = Eigen::Matrix<S, 3, 3>;
template <class S>
using Mat4 = Eigen::Matrix<S, 4, 4>;
template <class S>
using Mat6 = Eigen::Matrix<S, 6, 6>;
template <class S>
using Mat32 = Eigen::Matrix<S, 3, 2>;
template <class S>
using Vec2 = Eigen::Matrix<S, 2, 1>;
template <class S>
using Vec3 = Eigen::Matrix<S, 3, 1>;
template <class S>
using Vec6 = Eigen::Matrix<S, 6, 1>;

/// pi correctly rounded in S (M_PI would be double pi even for long double).
template <class S>
constexpr S pi() noexcept {
  return S(3.141592653589793238462643383279502884L);
}

/// The protected scalar coefficients. All take the angle t (any sign; they are even) and never return NaN for
/// finite t.
namespace coeff {

/// Horner evaluation of sum_k c[k] x^k (x = t^2).
template <class S, int N>
inline S horner(const S (&c)[N], S x) noexcept {
  S r = c[N - 1];
  for (int k = N - 2; k >= 0; --k) r = r * x + c[k];
  return r;
}

/// Switch points (angle, radians) between series and closed form; see the header comment.
constexpr double kSincSwitch = 1e-2;  // sinc has no cancellation: the series only avoids 0/0
constexpr double kCubicSwitch = 1.0;  // c(t), e(t): closed-form error ~6 eps / t^2
constexpr double kQ3Switch = 2.0;     // q3(t): closed-form error ~360 eps / t^4

/// sin(t) / t = sum (-1)^j t^2j / (2j+1)!
template <class S>
inline S sinc(S t) noexcept {
  const S a = std::abs(t);
  if (a < S(kSincSwitch)) {
    static constexpr S c[] = {S(1), S(-1) / S(6), S(1) / S(120), S(-1) / S(5040), S(1) / S(362880),
                              S(-1) / S(39916800), S(1) / S(6227020800.0L)};
    return horner(c, a * a);
  }
  return std::sin(a) / a;
}

/// (t - sin t) / t^3 = sum (-1)^j t^2j / (2j+3)!   (SO(3) J_l's W^2 coefficient, Barfoot's Q c1)
template <class S>
inline S c(S t) noexcept {
  const S a = std::abs(t);
  if (a < S(kCubicSwitch)) {
    static constexpr S k[] = {
        S(1) / S(6),                     S(-1) / S(120),
        S(1) / S(5040),                  S(-1) / S(362880),
        S(1) / S(39916800),              S(-1) / S(6227020800.0L),
        S(1) / S(1307674368000.0L),      S(-1) / S(355687428096000.0L),
        S(1) / S(121645100408832000.0L), S(-1) / S(51090942171709440000.0L),
        S(1) / S(25852016738884976640000.0L)};
    return horner(k, a * a);
  }
  return (a - std::sin(a)) / (a * a * a);
}

/// (sin t - t cos t) / t^3 = sum (-1)^j (2j+2) t^2j / (2j+3)!   (S2 exp derivative; J^-1 coefficient)
template <class S>
inline S e(S t) noexcept {
  const S a = std::abs(t);
  if (a < S(kCubicSwitch)) {
    static constexpr S k[] = {
        S(2) / S(6),                      S(-4) / S(120),
        S(6) / S(5040),                   S(-8) / S(362880),
        S(10) / S(39916800),              S(-12) / S(6227020800.0L),
        S(14) / S(1307674368000.0L),      S(-16) / S(355687428096000.0L),
        S(18) / S(121645100408832000.0L), S(-20) / S(51090942171709440000.0L),
        S(22) / S(25852016738884976640000.0L)};
    return horner(k, a * a);
  }
  return (std::sin(a) - a * std::cos(a)) / (a * a * a);
}

/// (1 - cos t) / t^2 = sinc(t/2)^2 / 2   (no cancellation in this form)
template <class S>
inline S b(S t) noexcept {
  const S s = sinc(t / 2);
  return s * s / 2;
}

/// (1 - (t/2) cot(t/2)) / t^2 = 1/t^2 - cot(t/2) / (2t): the W^2 coefficient of J^-1 (SO(3)).
/// Evaluated as e(t/2) / (4 sinc(t/2)), algebraically identical to the cot(t/2) form for all t and free of its
/// cancellation at small t; accurate near pi (cot -> 0). Pole at 2 pi.
template <class S>
inline S d(S t) noexcept {
  return e(t / 2) / (4 * sinc(t / 2));
}

/// (t/2) cot(t/2) = cos(t/2) / sinc(t/2)   (SE(2) V^-1 diagonal)
template <class S>
inline S half_cot(S t) noexcept {
  return std::cos(t / 2) / sinc(t / 2);
}

/// (t^2 + 2 cos t - 2) / (2 t^4) = c(t/2) (1 + sinc(t/2)) / 8   (Barfoot's Q c2; factored, no cancellation)
template <class S>
inline S q2(S t) noexcept {
  const S h = t / 2;
  return c(h) * (1 + sinc(h)) / 8;
}

/// (2t - 3 sin t + t cos t) / (2 t^5) = sum (-1)^j (j+1) t^2j / (2j+5)!   (Barfoot's Q c3; cancels badly)
template <class S>
inline S q3(S t) noexcept {
  const S a = std::abs(t);
  if (a < S(kQ3Switch)) {
    static constexpr S k[] = {S(1) / S(120),
                              S(-2) / S(5040),
                              S(3) / S(362880),
                              S(-4) / S(39916800),
                              S(5) / S(6227020800.0L),
                              S(-6) / S(1307674368000.0L),
                              S(7) / S(355687428096000.0L),
                              S(-8) / S(121645100408832000.0L),
                              S(9) / S(51090942171709440000.0L),
                              S(-10) / S(25852016738884976640000.0L),
                              S(11) / S(15511210043330985984000000.0L),
                              S(-12) / S(10888869450418352160768000000.0L),
                              S(13) / S(8841761993739701954543616000000.0L)};
    return horner(k, a * a);
  }
  const S a2 = a * a;
  return (2 * a - 3 * std::sin(a) + a * std::cos(a)) / (2 * a2 * a2 * a);
}

}  // namespace coeff

/// Euclidean norm without underflow/overflow (|v| ~ 1e-200 stays exact): max-abs scaling.
template <class Derived>
inline typename Derived::Scalar safe_norm(const Eigen::MatrixBase<Derived>& v) noexcept {
  using S = typename Derived::Scalar;
  const S m = v.cwiseAbs().maxCoeff();
  if (!(m > S(0)) || !std::isfinite(m)) return m;  // 0, or propagate inf/NaN
  return m * (v / m).norm();
}

/// The 3x3 cross-product matrix [w]x.
template <class Derived>
inline Eigen::Matrix<typename Derived::Scalar, 3, 3> skew3(const Eigen::MatrixBase<Derived>& w) noexcept {
  static_assert(Derived::SizeAtCompileTime == 3, "skew3 needs a 3-vector");
  using S = typename Derived::Scalar;
  Eigen::Matrix<S, 3, 3> W;
  W << S(0), -w(2), w(1), w(2), S(0), -w(0), -w(1), w(0), S(0);
  return W;
}

/// True when every entry is finite.
template <class Derived>
inline bool all_finite(const Eigen::MatrixBase<Derived>& m) noexcept {
  for (Eigen::Index j = 0; j < m.cols(); ++j)
    for (Eigen::Index i = 0; i < m.rows(); ++i)
      if (!std::isfinite(m(i, j))) return false;
  return true;
}

/// Max-abs deviation of an n x n block from a rotation: max(|R^T R - I|_max, |det R - 1|); +inf if not finite.
template <class Derived>
inline double rotation_error(const Eigen::MatrixBase<Derived>& R) noexcept {
  using S = typename Derived::Scalar;
  constexpr int N = Derived::RowsAtCompileTime;
  static_assert(N == Derived::ColsAtCompileTime && (N == 2 || N == 3), "rotation_error needs 2x2 or 3x3");
  if (!all_finite(R)) return std::numeric_limits<double>::infinity();
  const Eigen::Matrix<S, N, N> Rm = R;
  const S ortho = (Rm.transpose() * Rm - Eigen::Matrix<S, N, N>::Identity()).cwiseAbs().maxCoeff();
  const S det = std::abs(Rm.determinant() - S(1));
  return static_cast<double>(ortho > det ? ortho : det);
}

/// Max-abs deviation of a homogeneous matrix from a rigid transform (rotation block and bottom row).
template <class Derived>
inline double rigid_error(const Eigen::MatrixBase<Derived>& H) noexcept {
  constexpr int N = Derived::RowsAtCompileTime;
  static_assert(N == Derived::ColsAtCompileTime && (N == 3 || N == 4), "rigid_error needs 3x3 or 4x4");
  if (!all_finite(H)) return std::numeric_limits<double>::infinity();
  double err = rotation_error(H.template topLeftCorner<N - 1, N - 1>());
  for (int j = 0; j < N - 1; ++j) err = std::max(err, static_cast<double>(std::abs(H(N - 1, j))));
  err = std::max(err, static_cast<double>(std::abs(H(N - 1, N - 1) - 1)));
  return err;
}

namespace detail {
inline std::string fmt_err(const char* what, const char* property, double err, double tol) {
  std::ostringstream os;
  os << what << ": " << property << " (error " << err << " > tolerance " << tol << ")";
  return os.str();
}
}  // namespace detail

/// Throws DomainError if m has a NaN or inf entry; `what` names the argument in the message.
template <class Derived>
inline void check_finite(const Eigen::MatrixBase<Derived>& m, const char* what) {
  if (!all_finite(m)) throw DomainError(std::string(what) + ": contains NaN or inf");
}

/// Throws DomainError unless R is a rotation within tol (rotation_error); `what` names it in the message.
template <class Derived>
inline void check_rotation(const Eigen::MatrixBase<Derived>& R, double tol, const char* what) {
  check_finite(R, what);
  const double err = rotation_error(R);
  if (!(err <= tol)) throw DomainError(detail::fmt_err(what, "not a rotation (|R^T R - I|, |det R - 1|)", err, tol));
}

/// Throws DomainError unless H is a rigid transform within tol (rigid_error).
template <class Derived>
inline void check_rigid(const Eigen::MatrixBase<Derived>& H, double tol, const char* what) {
  check_finite(H, what);
  const double err = rigid_error(H);
  if (!(err <= tol))
    throw DomainError(detail::fmt_err(what, "not a rigid transform (rotation block or bottom row)", err, tol));
}

}  // namespace lie
}  // namespace liesvf
