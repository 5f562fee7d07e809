#pragma once
// Internal (not installed): the spline coupling flow F of docs/conventions.md ("The spline coupling flow"), by
// the operations of python/liesvf/spline.py (SplineCouplingFlow): the forward map with its closed-form Jacobian,
// the exact inverse and the conditioning certificate. The kernels allocate nothing and never throw: their scratch
// memory is the Workspace's cond_act_, cond_grad_ and bins_ (sized by size_workspace).
#include <Eigen/Core>
#include <vector>

#include "liesvf/field/vector_field.hpp"

namespace liesvf::detail {

/// One coupling layer: it moves coordinate `coordinate` (= l mod d), conditioned on the others c. Its conditioner
/// is N(c) = L_c (W_H a_H + b_H), a_0 = c, a_k = tanh(W_{k-1} a_{k-1} + b_{k-1}); for d = 1 there is no W and
/// N = L_c b[0].
struct SplineLayer {
  int coordinate = 0;
  std::vector<Eigen::MatrixXd> W;  // flow.l.cond.k.weight [out x in], k = 0..H (empty for d = 1)
  std::vector<Eigen::VectorXd> b;  // flow.l.cond.k.bias [out], k = 0..H (d = 1: b[0] only, [bins - 1])
  std::vector<Eigen::MatrixXd> Wt;  // W[k]^T, stored: the conditioner's reverse pass multiplies by it

  /// Fills Wt from W (the loader calls it once W is final).
  void transpose_weights();
};

/// The flow's immutable data (part of the field's model).
struct SplineFlow {
  int d = 0;               // tangent dimension
  int np = 0;              // box coordinates: the first np; the others (R) form the rotation ball
  int bins = 0;            // K, uniform bins of width 2 / K on [-1, 1]
  double log_slope = 0;    // E: every slope in [e^-2E, e^2E]
  double lipschitz = 0;    // L_c: Lip(N) <= L_c
  std::vector<int> hidden; // conditioner widths H_k (the same for every layer; empty for d = 1)
  std::vector<SplineLayer> layers;
};

/// docs/conventions.md "Conditioning certificate": by the operations of liesvf.spline.spline_certificate, so that
/// the loader can compare it with the file's bound_* entries.
ConditioningBounds spline_certificate(int d, int np, int layers, double log_slope, double lipschitz) noexcept;

struct SplineKernels {
  using Workspace = VectorField::Workspace;
  using Vector = VectorField::Vector;
  using Matrix = VectorField::Matrix;

  static void size_workspace(const SplineFlow& flow, Workspace& ws);
  static bool fits(const SplineFlow& flow, const Workspace& ws) noexcept;
  /// f = F(u), and J_F(u) into *jacobian when given (each layer replaces row i of J by row_l J).
  static void forward(const SplineFlow& flow, Workspace& ws, const Vector& u, Vector& f, Matrix* jacobian) noexcept;
  /// u = F^-1(f), exactly: per layer, last first, the bin of the output and the root of a quadratic.
  static void inverse(const SplineFlow& flow, Workspace& ws, const Vector& f, Vector& u) noexcept;
};

}  // namespace liesvf::detail
