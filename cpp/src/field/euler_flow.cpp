// The Euler flow F(u) = u_K, u_{k+1} = u_k + dt h(u_k), h = alpha psi, psi = s (N - N(0)) a tanh MLP, with its
// Jacobian in closed form and the fixed-point inverse (docs/conventions.md, "The bounded flow and the field").
// FieldKernels::flow and inverse_flow are the entry points of either flow: a spline file goes to SplineKernels
// (spline_flow.cpp). Allocation-free, exception-free.
#include <algorithm>
#include <cmath>

#include "field_kernels.hpp"
#include "simd_kernels.hpp"

namespace liesvf::detail {

// N(u) = W_L tanh(... tanh(W_0 u + b_0) ...) + b_L, and into *gn its Jacobian dN/du (forward mode:
// act_k' = diag(1 - act_k^2) W_k act_{k-1}'). Each layer k >= 1 is one product W_k [act_{k-1} | act_{k-1}'];
// the input layer computes only W_0 u, its Jacobian is diag(1 - act_0^2) W_0 directly (W_0 I would give the
// same bits: every kernel's product with a unit vector is exact). Without the Jacobian only the first column
// is computed, by the same operations (gemm), so N(0) - n0 is exactly 0.
void FieldKernels::mlp(const FieldModel& m, Workspace& ws, const Vector& u, Vector& n, Matrix* gn) noexcept {
  const std::size_t L = m.hidden.size();
  const int d = m.d, cols = gn ? d + 1 : 1;
  // Successive evaluations (the Euler steps) walk the weights in alternating directions: a W_1 as large as
  // the L2 (the paper model's 2 MiB) then hits in cache for the part the previous pass touched last. The
  // direction changes no result.
  static thread_local bool reverse = false;
  reverse = !reverse;
  double x0[VectorField::kMaxDim * (VectorField::kMaxDim + 1)] = {};  // [u | I], d x (d+1) (only for L = 0)
  for (int i = 0; i < d; ++i) {
    x0[i] = u(i);
    x0[(i + 1) * d + i] = 1.0;
  }
  const double* X = x0;
  Eigen::Index ldx = d;
  for (std::size_t k = 0; k < L; ++k) {
    Eigen::MatrixXd& Y = ws.jac_[k];
    const Eigen::Index H = Y.rows();
    gemm(k == 0 ? 1 : cols, m, k, X, ldx, Y.data(), H, reverse);
    double* a = Y.data();
    const double* b = m.b[k].data();
    static const detail::TanhKernel simd_tanh = detail::simd_tanh();
    if (simd_tanh) {
      simd_tanh(a, b, H);
    } else {
      for (Eigen::Index i = 0; i < H; ++i) a[i] = std::tanh(a[i] + b[i]);
    }
    if (k == 0) {
      for (int c = 1; c < cols; ++c) Y.col(c).array() = m.W[0].col(c - 1).array() * (1.0 - Y.col(0).array().square());
    } else {
      for (int c = 1; c < cols; ++c) Y.col(c).array() *= 1.0 - Y.col(0).array().square();
    }
    X = Y.data();
    ldx = H;
  }
  double y[VectorField::kMaxDim * (VectorField::kMaxDim + 1)];
  gemm(cols, m, L, X, ldx, y, d, reverse);
  n.resize(d);
  for (int i = 0; i < d; ++i) n(i) = y[i] + m.b[L](i);
  if (gn) {
    gn->resize(d, d);
    for (int c = 0; c < d; ++c)
      for (int i = 0; i < d; ++i) (*gn)(i, c) = y[(c + 1) * d + i];
  }
}

// h(u) = alpha(u) psi(u) and into *gh its Jacobian alpha grad psi + psi grad alpha^T. Returns false when u is
// on or outside the domain's boundary (h = 0 and grad h = 0 there, and the MLP is skipped).
bool FieldKernels::h(const FieldModel& m, Workspace& ws, const Vector& u, Vector& hv, Matrix* gh) noexcept {
  const int d = m.d, np = m.np;
  double sq = 0;
  for (int i = np; i < d; ++i) sq += u(i) * u(i);
  const double a_ori = 1.0 - sq;
  bool inside = a_ori > 0;
  double f[3] = {1, 1, 1};
  for (int i = 0; i < np; ++i) {
    f[i] = 1.0 - u(i) * u(i);
    inside = inside && f[i] > 0;
  }
  hv.setZero(d);
  if (gh) gh->setZero(d, d);
  if (!inside) return false;

  double a_pos = 1.0;
  for (int i = 0; i < np; ++i) a_pos *= f[i];
  Vector ga(d);
  for (int i = 0; i < np; ++i) {
    double others = 1.0;  // prod_{j != i} f_j, without dividing (no 0/0 at a face)
    for (int j = 0; j < np; ++j)
      if (j != i) others *= f[j];
    ga(i) = -2.0 * u(i) * others * a_ori;
  }
  for (int i = np; i < d; ++i) ga(i) = a_pos * (-2.0 * u(i));
  const double alpha = a_pos * a_ori;

  Vector n;
  Matrix gn;
  mlp(m, ws, u, n, gh ? &gn : nullptr);
  const Vector psi = m.s * (n - m.n0);
  hv = alpha * psi;
  if (gh) {
    gh->noalias() = (alpha * m.s) * gn;
    gh->noalias() += psi * ga.transpose();
  }
  return true;
}

// F(u) and J_F: the spline flow's, or K Euler steps with J propagated as J <- (I + dt grad h) J.
void FieldKernels::flow(const FieldModel& m, Workspace& ws, const Vector& u0, Vector& f, Matrix* J) noexcept {
  if (m.flow == FlowType::Spline) return SplineKernels::forward(m.spline, ws, u0, f, J);
  Vector u = u0, hv;
  Matrix G, GJ;
  if (J) J->setIdentity(m.d, m.d);
  for (int k = 0; k < m.steps; ++k) {
    // Outside the domain h = 0, so u (and J) no longer change: the remaining steps are the identity.
    if (!h(m, ws, u, hv, J ? &G : nullptr)) break;
    if (J) {
      GJ.noalias() = G * (*J);
      *J += m.dt * GJ;
    }
    u += m.dt * hv;
  }
  f = u;
}

// F^-1(f): exact for the spline flow; per Euler step a fixed-point iteration (false: not converged).
bool FieldKernels::inverse_flow(const FieldModel& m, Workspace& ws, const Vector& f, double tol, int max_iter,
                                Vector& out) noexcept {
  if (m.flow == FlowType::Spline) {
    SplineKernels::inverse(m.spline, ws, f, out);
    return true;
  }
  Vector next = f, cur, hv, upd;
  bool converged = true;
  for (int k = 0; k < m.steps; ++k) {
    cur = next;
    bool ok = false;
    for (int it = 0; it < max_iter; ++it) {
      h(m, ws, cur, hv, nullptr);
      upd = next - m.dt * hv;
      const double delta = (upd - cur).cwiseAbs().maxCoeff();
      cur = upd;
      if (delta <= tol * std::max(1.0, cur.cwiseAbs().maxCoeff())) {
        ok = true;
        break;
      }
    }
    converged = converged && ok;
    next = cur;
  }
  out = next;
  return converged;
}

}  // namespace liesvf::detail
