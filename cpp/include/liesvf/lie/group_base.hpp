#pragma once
// What every matrix group shares, written once (as manif's LieGroupBase): a group is a stateless struct G that
// derives from GroupBase<G, RotDim, Rigid>, states its names and defines its own maps; the base derives the sizes
// and types from (RotDim, Rigid) and adds the maps that follow from the others. docs/conventions.md.
//
//   G defines:   kName ("SO3"), kWhat (how errors name a pose: "SO(3) rotation"), kTangentName ("omega"),
//                kPoseName ("R" or "H"), kTangentLayout ("[v; omega]"), and the maps exp, log, hat, vee, adjoint,
//                left_jacobian, left_jacobian_inv (static, templated on the scalar, noexcept, no allocation).
//   the base:    sizes kRotDim, kRotDof (1 or 3), kPosDof (translation coordinates, 0 for a rotation group), kDof,
//                kRotBegin (the rotation coordinates are tangent(kRotBegin .. kRotBegin + kRotDof - 1): twists are
//                linear first), kPoseRows; types Tangent<S>, Pose<S>, Jacobian<S>, Point<S>; and the maps
//                right_jacobian(x) = left_jacobian(-x), right_jacobian_inv, inverse, compose, act, is_valid,
//                validate, rotation_angle.
//
// The namespaces so2, so3, se2, se3 keep their free functions (the public C++ API): so3::exp(w) is lie::SO3::exp(w).
// They are declared by LIESVF_LIE_GROUP_FUNCTIONS below, once, instead of being written out in every header.
#include "liesvf/lie/common.hpp"

namespace liesvf {
namespace lie {

template <class G, int RotDim, bool Rigid>
struct GroupBase {
  static_assert(RotDim == 2 || RotDim == 3, "a matrix group here rotates 2-D or 3-D space");
  static constexpr int kRotDim = RotDim;                       // the rotation block is kRotDim x kRotDim
  static constexpr bool kRigid = Rigid;                        // pose [[R, p], [0, 1]] (else just R)
  static constexpr int kRotDof = RotDim == 2 ? 1 : 3;          // the rotation's tangent coordinates
  static constexpr int kPosDof = Rigid ? RotDim : 0;           // the translation's tangent coordinates
  static constexpr int kDof = kPosDof + kRotDof;               // the tangent (Lie algebra) dimension d
  static constexpr int kRotBegin = kPosDof;                    // linear first: [v; omega]
  static constexpr int kPoseRows = Rigid ? RotDim + 1 : RotDim;  // poses are kPoseRows x kPoseRows

  template <class S>
  using Tangent = Eigen::Matrix<S, kDof, 1>;
  template <class S>
  using Pose = Eigen::Matrix<S, kPoseRows, kPoseRows>;
  template <class S>
  using Jacobian = Eigen::Matrix<S, kDof, kDof>;
  template <class S>
  using Point = Eigen::Matrix<S, kRotDim, 1>;

  /// J_r(x) = J_l(-x).
  template <class D>
  static Jacobian<typename D::Scalar> right_jacobian(const Eigen::MatrixBase<D>& x) noexcept {
    return G::left_jacobian(Tangent<typename D::Scalar>(-x));
  }
  /// J_r(x)^-1 = J_l(-x)^-1.
  template <class D>
  static Jacobian<typename D::Scalar> right_jacobian_inv(const Eigen::MatrixBase<D>& x) noexcept {
    return G::left_jacobian_inv(Tangent<typename D::Scalar>(-x));
  }

  /// X^-1: R^T, or [[R^T, -R^T p], [0, 1]] for a rigid motion.
  template <class D>
  static Pose<typename D::Scalar> inverse(const Eigen::MatrixBase<D>& X) noexcept {
    static_assert(D::RowsAtCompileTime == kPoseRows && D::ColsAtCompileTime == kPoseRows, "inverse: pose shape");
    using S = typename D::Scalar;
    if constexpr (!Rigid) {
      return X.transpose();
    } else {
      Pose<S> Xi = Pose<S>::Identity();
      const Eigen::Matrix<S, RotDim, RotDim> Rt = X.template topLeftCorner<RotDim, RotDim>().transpose();
      Xi.template topLeftCorner<RotDim, RotDim>() = Rt;
      Xi.template topRightCorner<RotDim, 1>() = -(Rt * X.template topRightCorner<RotDim, 1>());
      return Xi;
    }
  }

  /// A B (a rigid motion's bottom row kept exactly [0 ... 0 1]).
  template <class DA, class DB>
  static Pose<typename DA::Scalar> compose(const Eigen::MatrixBase<DA>& A, const Eigen::MatrixBase<DB>& B) noexcept {
    using S = typename DA::Scalar;
    if constexpr (!Rigid) {
      return A * B;
    } else {
      Pose<S> C = Pose<S>::Identity();
      C.template topLeftCorner<RotDim, RotDim>() =
          A.template topLeftCorner<RotDim, RotDim>() * B.template topLeftCorner<RotDim, RotDim>();
      C.template topRightCorner<RotDim, 1>() =
          A.template topLeftCorner<RotDim, RotDim>() * B.template topRightCorner<RotDim, 1>() +
          A.template topRightCorner<RotDim, 1>();
      return C;
    }
  }

  /// X acting on a point: R p (+ t for a rigid motion).
  template <class DX, class DP>
  static Point<typename DX::Scalar> act(const Eigen::MatrixBase<DX>& X, const Eigen::MatrixBase<DP>& p) noexcept {
    if constexpr (!Rigid) {
      return X * p;
    } else {
      return X.template topLeftCorner<RotDim, RotDim>() * p + X.template topRightCorner<RotDim, 1>();
    }
  }

  /// True if X is a finite group element within tol (lie::rotation_error / lie::rigid_error).
  template <class D>
  static bool is_valid(const Eigen::MatrixBase<D>& X, double tol = kDefaultTolerance) noexcept {
    if constexpr (!Rigid) {
      return rotation_error(X) <= tol;
    } else {
      return rigid_error(X) <= tol;
    }
  }
  /// Throws DomainError unless is_valid(X, tol); `what` names X in the message (default G::kWhat).
  template <class D>
  static void validate(const Eigen::MatrixBase<D>& X, double tol = kDefaultTolerance, const char* what = G::kWhat) {
    if constexpr (!Rigid) {
      check_rotation(X, tol, what);
    } else {
      check_rigid(X, tol, what);
    }
  }

  /// The rotation angle of a tangent: |omega| (SO(2), SE(2): |theta|); the chart is the open ball angle < pi.
  template <class D>
  static typename D::Scalar rotation_angle(const Eigen::MatrixBase<D>& x) noexcept {
    return x.template segment<kRotDof>(kRotBegin).norm();
  }
};

}  // namespace lie
}  // namespace liesvf

/// The free functions of a group's namespace, each the group struct's map of the same name (so3::exp(w) is
/// lie::SO3::exp(w)). The tangent set takes Eigen tangents; SO(2), whose free tangent API is a scalar, writes
/// its own and uses only the pose set.
#define LIESVF_LIE_POSE_FUNCTIONS(G)                                                                               \
  template <class D>                                                                                               \
  inline auto inverse(const Eigen::MatrixBase<D>& X) noexcept {                                                    \
    return G::inverse(X);                                                                                          \
  }                                                                                                                \
  template <class DA, class DB>                                                                                    \
  inline auto compose(const Eigen::MatrixBase<DA>& A, const Eigen::MatrixBase<DB>& B) noexcept {                   \
    return G::compose(A, B);                                                                                       \
  }                                                                                                                \
  template <class DX, class DP>                                                                                    \
  inline auto act(const Eigen::MatrixBase<DX>& X, const Eigen::MatrixBase<DP>& p) noexcept {                       \
    return G::act(X, p);                                                                                           \
  }                                                                                                                \
  template <class D>                                                                                               \
  inline bool is_valid(const Eigen::MatrixBase<D>& X, double tol = ::liesvf::lie::kDefaultTolerance) noexcept {    \
    return G::is_valid(X, tol);                                                                                    \
  }                                                                                                                \
  template <class D>                                                                                               \
  inline void validate(const Eigen::MatrixBase<D>& X, double tol = ::liesvf::lie::kDefaultTolerance,               \
                       const char* what = G::kWhat) {                                                              \
    G::validate(X, tol, what);                                                                                     \
  }

#define LIESVF_LIE_TANGENT_FUNCTIONS(G)                                                                            \
  template <class D>                                                                                               \
  inline auto exp(const Eigen::MatrixBase<D>& x) noexcept {                                                        \
    return G::exp(x);                                                                                              \
  }                                                                                                                \
  template <class D>                                                                                               \
  inline auto log(const Eigen::MatrixBase<D>& X) noexcept {                                                        \
    return G::log(X);                                                                                              \
  }                                                                                                                \
  template <class D>                                                                                               \
  inline auto hat(const Eigen::MatrixBase<D>& x) noexcept {                                                        \
    return G::hat(x);                                                                                              \
  }                                                                                                                \
  template <class D>                                                                                               \
  inline auto vee(const Eigen::MatrixBase<D>& M) noexcept {                                                        \
    return G::vee(M);                                                                                              \
  }                                                                                                                \
  template <class D>                                                                                               \
  inline auto adjoint(const Eigen::MatrixBase<D>& X) noexcept {                                                    \
    return G::adjoint(X);                                                                                          \
  }                                                                                                                \
  template <class D>                                                                                               \
  inline auto left_jacobian(const Eigen::MatrixBase<D>& x) noexcept {                                              \
    return G::left_jacobian(x);                                                                                    \
  }                                                                                                                \
  template <class D>                                                                                               \
  inline auto right_jacobian(const Eigen::MatrixBase<D>& x) noexcept {                                             \
    return G::right_jacobian(x);                                                                                   \
  }                                                                                                                \
  template <class D>                                                                                               \
  inline auto left_jacobian_inv(const Eigen::MatrixBase<D>& x) noexcept {                                          \
    return G::left_jacobian_inv(x);                                                                                \
  }                                                                                                                \
  template <class D>                                                                                               \
  inline auto right_jacobian_inv(const Eigen::MatrixBase<D>& x) noexcept {                                         \
    return G::right_jacobian_inv(x);                                                                               \
  }
