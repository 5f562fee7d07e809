// The spline coupling flow: see spline_flow.hpp and docs/conventions.md ("The spline coupling flow"). Every formula
// is python/liesvf/spline.py's, in its operation order where that costs nothing, so that the two agree to rounding.
#include "spline_flow.hpp"

#include "simd_kernels.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace liesvf::detail {

using Vector = SplineKernels::Vector;
using Matrix = SplineKernels::Matrix;
using Workspace = SplineKernels::Workspace;
using TanhKernel = detail::TanhKernel;
using GemvKernel = detail::GemvKernel;

namespace {

// The largest slope of one factor max(0, 1 - |v|^2)^2 of beta: 4 |v| (1 - |v|^2) <= 8 / (3 sqrt 3).
const double kBetaFactorSlope = 8.0 / (3.0 * std::sqrt(3.0));

// The columns of Workspace::bins_ (bins + 1 rows; the per-output vectors use the first bins - 1).
enum Column : int {
  kTanhN,      // tanh(N(c)) [K-1]
  kProb,       // p = softmax(e) [K-1]
  kSlope,      // knot slopes D_k [K+1] (D_0 = D_K = 1)
  kKnot,       // knot values y_k [K+1]
  kGradE,      // a = dS/de [K-1]
  kCotangent,  // E beta a (1 - tanh^2 N): the conditioner's output cotangent [K-1]
  kColumns
};

// The Workspace's spline buffers, as the helpers below see them (only SplineKernels may open a Workspace).
struct Scratch {
  std::vector<Eigen::VectorXd>& cond_act;  // conditioner hidden activations [H_k]
  Eigen::VectorXd& cond_grad;              // conditioner reverse-mode gradient [max(d - 1, H_k)]
  Eigen::MatrixXd& bins;                   // [(K + 1) x kColumns]
};

// beta, d beta/du, rho and d rho/du of the layer moving coordinate i (spline.py _beta_rho, in its operation order).
struct Fibre {
  double beta = 1, rho = 1;
  Vector grad_beta, grad_rho;
};

Fibre fibre(const SplineFlow& flow, const Vector& u, int i) noexcept {
  constexpr int kMax = VectorField::kMaxDim;
  const int d = flow.d, np = flow.np;
  Fibre fb;
  fb.grad_beta.setZero(d);
  fb.grad_rho.setZero(d);
  // the box coordinates j != i: factors f_j^2, f_j = max(0, 1 - u_j^2)
  int box[kMax];
  double f[kMax], f2[kMax];
  int nb = 0;
  double box_product = 1.0;
  for (int j = 0; j < np; ++j) {
    if (j == i) continue;
    box[nb] = j;
    f[nb] = std::max(0.0, 1.0 - u(j) * u(j));
    f2[nb] = f[nb] * f[nb];
    box_product *= f2[nb];
    ++nb;
  }
  // the ball without i: one factor q^2, q = max(0, 1 - sum_j u_j^2)
  bool ball = false;
  double sq = 0;
  for (int j = np; j < d; ++j) {
    if (j == i) continue;
    sq += u(j) * u(j);
    ball = true;
  }
  const double q = ball ? std::max(0.0, 1.0 - sq) : 1.0, q2 = ball ? q * q : 1.0;
  fb.beta = box_product * q2;
  // d beta/du_j = -4 u_j f_j (prod of the other box factors) q^2: the other factors multiplied, not beta divided
  // (no 0/0 on a face), as products from the left and from the right
  double left[kMax], right[kMax];
  for (int k = 0; k < nb; ++k) left[k] = k == 0 ? 1.0 : left[k - 1] * f2[k - 1];
  for (int k = nb - 1; k >= 0; --k) right[k] = k == nb - 1 ? 1.0 : right[k + 1] * f2[k + 1];
  for (int k = 0; k < nb; ++k) fb.grad_beta(box[k]) = -4.0 * u(box[k]) * f[k] * (left[k] * right[k]) * q2;
  if (!ball) return fb;
  for (int j = np; j < d; ++j)
    if (j != i) fb.grad_beta(j) = -4.0 * u(j) * (q * box_product);
  if (i >= np) {  // a rotation coordinate's fibre is the chord of the ball
    fb.rho = std::sqrt(q);
    if (fb.rho > 0)
      for (int j = np; j < d; ++j)
        if (j != i) fb.grad_rho(j) = -u(j) / fb.rho;
  }
  return fb;
}

// y = W_k x (transposed: W_k^T x) by the run-time dispatched GEMV where the CPU has one (the default build's Eigen
// is SSE2 only: these products were 40 % of a layer), else Eigen. x and y must not overlap.
void product(const SplineLayer& layer, std::size_t k, bool transposed, const double* x, double* y) noexcept {
  static const GemvKernel simd_gemv = detail::simd_gemv();
  const Eigen::MatrixXd& W = transposed ? layer.Wt[k] : layer.W[k];
  if (simd_gemv) {
    simd_gemv(W.data(), W.rows(), W.cols(), x, y);
  } else {
    Eigen::Map<Eigen::VectorXd>(y, W.rows()).noalias() = W * Eigen::Map<const Eigen::VectorXd>(x, W.cols());
  }
}

// tanh(N(c)) into bins(:, kTanhN), c = (u_j)_{j != i}; the hidden activations stay in cond_act for
// conditioner_vjp (spline.py _conditioner).
void conditioner(const SplineFlow& flow, const SplineLayer& layer, Scratch& scratch, const Vector& u) noexcept {
  auto th = scratch.bins.col(kTanhN).head(flow.bins - 1);
  if (layer.W.empty()) {  // d = 1: a learned constant
    th.array() = (flow.lipschitz * layer.b[0]).array().tanh();
    return;
  }
  Vector c(flow.d - 1);
  for (int j = 0, k = 0; j < flow.d; ++j)
    if (j != layer.coordinate) c(k++) = u(j);
  // the tanh's are most of a layer's cost: the evaluator's vectorised tanh where the CPU has one (a few ulp)
  static const TanhKernel simd_tanh = detail::simd_tanh();
  const std::size_t H = flow.hidden.size();
  for (std::size_t k = 0; k < H; ++k) {
    Eigen::VectorXd& a = scratch.cond_act[k];
    product(layer, k, false, k == 0 ? c.data() : scratch.cond_act[k - 1].data(), a.data());
    if (simd_tanh) {
      simd_tanh(a.data(), layer.b[k].data(), a.size());
    } else {
      a.array() = (a + layer.b[k]).array().tanh();
    }
  }
  product(layer, H, false, H == 0 ? c.data() : scratch.cond_act[H - 1].data(), th.data());
  if (simd_tanh) {
    th = flow.lipschitz * (th + layer.b[H]);
    simd_tanh(th.data(), nullptr, th.size());
  } else {
    th.array() = (flow.lipschitz * (th + layer.b[H])).array().tanh();
  }
}

// g = v^T dN/dc into cond_grad (d - 1 entries) for v = bins(:, kCotangent), in reverse mode through the tanh
// layers (spline.py _conditioner_vjp). Overwrites cond_act (not needed afterwards).
void conditioner_vjp(const SplineFlow& flow, const SplineLayer& layer, Scratch& scratch) noexcept {
  const auto v = scratch.bins.col(kCotangent).head(flow.bins - 1);
  Eigen::VectorXd& g = scratch.cond_grad;
  const std::size_t H = flow.hidden.size();
  product(layer, H, true, v.data(), g.data());
  g.head(layer.W[H].cols()) *= flow.lipschitz;
  for (std::size_t k = H; k-- > 0;) {
    Eigen::VectorXd& a = scratch.cond_act[k];
    a.array() = g.head(a.size()).array() * (1.0 - a.array() * a.array());
    product(layer, k, true, a.data(), g.data());
  }
}

// From tanh(N): p = softmax(e), e = E beta tanh(N) (max subtracted first, and scaled by the reciprocal sum, as
// torch.softmax), the knot slopes D (ends 1) and the knot values y (spline.py _knots).
void knots(const SplineFlow& flow, Scratch& scratch, double beta) noexcept {
  const int K = flow.bins;
  const double w = 2.0 / K;
  const auto th = scratch.bins.col(kTanhN);
  auto p = scratch.bins.col(kProb), D = scratch.bins.col(kSlope), y = scratch.bins.col(kKnot);
  const double scale = flow.log_slope * beta;
  double top = -std::numeric_limits<double>::infinity();
  for (int k = 0; k < K - 1; ++k) {
    p(k) = scale * th(k);
    top = std::max(top, p(k));
  }
  double sum = 0;
  for (int k = 0; k < K - 1; ++k) {
    p(k) = std::exp(p(k) - top);
    sum += p(k);
  }
  const double inv = 1.0 / sum;
  for (int k = 0; k < K - 1; ++k) p(k) *= inv;
  D(0) = 1.0;
  for (int k = 1; k < K; ++k) D(k) = (K - 1) * p(k - 1);
  D(K) = 1.0;
  y(0) = -1.0;
  double area = 0;  // the cumulative sum of the bins' trapezoids
  for (int k = 0; k < K; ++k) {
    area += 0.5 * w * (D(k) + D(k + 1));
    y(k + 1) = -1.0 + area;
  }
}

// S(t) and S'(t) for |t| < 1 (spline.py _spline).
void spline(const SplineFlow& flow, const Scratch& scratch, double t, double& s, double& ds) noexcept {
  const int K = flow.bins;
  const double w = 2.0 / K;
  const auto D = scratch.bins.col(kSlope), y = scratch.bins.col(kKnot);
  const int k = std::clamp(static_cast<int>(std::floor((t + 1.0) / w)), 0, K - 1);
  const double tau = (t - (-1.0 + k * w)) / w;
  const double d0 = D(k), d1 = D(k + 1);
  s = y(k) + w * (d0 * tau + 0.5 * (d1 - d0) * tau * tau);
  ds = d0 + (d1 - d0) * tau;
}

// a = dS(t)/de into bins(:, kGradE) for |t| < 1 (spline.py _dspline_de): a_k = D_k phi_k - p_k sum_m D_m phi_m,
// phi_m = dS/dD_m = w Q((t - x_{m-1}) / w).
void spline_gradient(const SplineFlow& flow, Scratch& scratch, double t) noexcept {
  const int K = flow.bins;
  const double w = 2.0 / K;
  const auto D = scratch.bins.col(kSlope), p = scratch.bins.col(kProb);
  auto a = scratch.bins.col(kGradE);
  double total = 0;
  for (int m = 1; m < K; ++m) {
    const double r = (t - (-1.0 + w * (m - 1))) / w;
    // Q(r) = 0, r^2/2, 1 - (2 - r)^2/2, 1 on r <= 0, <= 1, <= 2, > 2, as spline.py writes it
    const double lo = std::clamp(r, 0.0, 1.0), hi = std::clamp(r - 1.0, 0.0, 1.0);
    a(m - 1) = D(m) * (w * (0.5 * lo * lo + hi - 0.5 * hi * hi));
    total += a(m - 1);
  }
  for (int k = 0; k < K - 1; ++k) a(k) = a(k) - p(k) * total;
}

// One layer, in place: u_i <- rho S(u_i / rho), and into *row row i of its Jacobian (spline.py _layer). Returns
// false where the layer is the identity and leaves u (and *row = e_i) exactly: beta = 0 (a conditioning
// coordinate on or outside the boundary, so e = 0) or |t| >= 1 (S(t) = t). torch evaluates the formulas there
// and gets the identity to rounding.
bool layer_forward(const SplineFlow& flow, const SplineLayer& layer, Scratch& scratch, Vector& u,
                   Vector* row) noexcept {
  const int d = flow.d, i = layer.coordinate;
  if (row) row->setUnit(d, i);
  const Fibre fb = fibre(flow, u, i);
  if (fb.beta == 0) return false;
  const double t = u(i) / fb.rho;  // rho > 0: beta has the factor rho^4 when i is a rotation coordinate
  if (!(std::abs(t) < 1.0)) return false;
  conditioner(flow, layer, scratch, u);
  knots(flow, scratch, fb.beta);
  double s, ds;
  spline(flow, scratch, t, s, ds);
  u(i) = fb.rho * s;
  if (!row) return true;

  // J_ij = d rho/du_j (S - t S') + rho sum_k a_k d e_k/du_j, d e_k/du_j = E (tanh N_k d beta/du_j +
  // beta (1 - tanh^2 N_k) d N_k/du_j); J_ii = S'
  spline_gradient(flow, scratch, t);
  const int nout = flow.bins - 1;
  const double E = flow.log_slope;
  const auto th = scratch.bins.col(kTanhN).head(nout), a = scratch.bins.col(kGradE).head(nout);
  double a_th = 0;
  for (int k = 0; k < nout; ++k) a_th += a(k) * th(k);
  Vector r = (E * a_th) * fb.grad_beta;
  if (d > 1) {
    auto v = scratch.bins.col(kCotangent);
    for (int k = 0; k < nout; ++k) v(k) = E * fb.beta * a(k) * (1.0 - th(k) * th(k));
    conditioner_vjp(flow, layer, scratch);
    for (int j = 0, c = 0; j < d; ++j)
      if (j != i) r(j) += scratch.cond_grad(c++);
  }
  *row = fb.rho * r + (s - t * ds) * fb.grad_rho;
  (*row)(i) = ds;
  return true;
}

double sigma_max_2x2(double shear, double slope) noexcept {  // of [[1, 0], [shear, slope]] (spline.py)
  const double t = 1.0 + shear * shear + slope * slope;
  return std::sqrt(0.5 * (t + std::sqrt(std::max(t * t - 4.0 * slope * slope, 0.0))));
}

}  // namespace

void SplineLayer::transpose_weights() {
  Wt.clear();
  for (const Eigen::MatrixXd& w : W) Wt.emplace_back(w.transpose());
}

ConditioningBounds spline_certificate(int d, int np, int layers, double log_slope, double lipschitz) noexcept {
  const double E = log_slope, Lc = lipschitz;
  const double s_max = std::exp(2.0 * E), s_min = 1.0 / s_max;
  const int nrot = d - np;
  double sig_max = 1.0, sig_min = 1.0;
  for (int l = 0; l < layers; ++l) {
    const int i = l % d;
    double lo = s_min, hi = s_max;
    if (d > 1) {
      // the layer's row is (g, s) with |g| <= shear: beta's factors, the conditioner and, for a rotation
      // coordinate of a ball of dimension >= 2, the chord's d rho
      const int nfactors = (np - (i < np ? 1 : 0)) + ((nrot - (i >= np ? 1 : 0)) > 0 ? 1 : 0);
      double shear = 4.0 * E * (kBetaFactorSlope * std::sqrt(static_cast<double>(nfactors)) + Lc);
      if (i >= np && nrot >= 2) shear += 2.0 * E * s_max;
      hi = sigma_max_2x2(shear, s_max);
      lo = s_min / sigma_max_2x2(shear, s_min);
    }
    sig_max *= hi;
    sig_min *= lo;
  }
  return {s_min, s_max, std::pow(s_min, layers), std::pow(s_max, layers), sig_min, sig_max};
}

void SplineKernels::size_workspace(const SplineFlow& flow, Workspace& ws) {
  ws.cond_act_.clear();
  Eigen::Index widest = flow.d - 1;
  for (int h : flow.hidden) {
    ws.cond_act_.emplace_back(Eigen::VectorXd::Zero(h));
    widest = std::max<Eigen::Index>(widest, h);
  }
  ws.cond_grad_.setZero(widest);
  ws.bins_.setZero(flow.bins + 1, kColumns);
}

bool SplineKernels::fits(const SplineFlow& flow, const Workspace& ws) noexcept {
  if (ws.cond_act_.size() != flow.hidden.size()) return false;
  Eigen::Index widest = flow.d - 1;
  for (std::size_t k = 0; k < flow.hidden.size(); ++k) {
    if (ws.cond_act_[k].size() != flow.hidden[k]) return false;
    widest = std::max<Eigen::Index>(widest, flow.hidden[k]);
  }
  return ws.cond_grad_.size() == widest && ws.bins_.rows() == flow.bins + 1 && ws.bins_.cols() == kColumns;
}

void SplineKernels::forward(const SplineFlow& flow, Workspace& workspace, const Vector& u, Vector& f,
                            Matrix* jacobian) noexcept {
  Scratch scratch{workspace.cond_act_, workspace.cond_grad_, workspace.bins_};
  f = u;
  if (jacobian) jacobian->setIdentity(flow.d, flow.d);
  Vector row;
  for (const SplineLayer& layer : flow.layers) {
    // J <- J with row i replaced by row_l J (an identity layer leaves it)
    if (layer_forward(flow, layer, scratch, f, jacobian ? &row : nullptr) && jacobian) {
      const Vector new_row = jacobian->transpose() * row;
      jacobian->row(layer.coordinate) = new_row.transpose();
    }
  }
}

void SplineKernels::inverse(const SplineFlow& flow, Workspace& workspace, const Vector& f, Vector& u) noexcept {
  const int K = flow.bins;
  const double w = 2.0 / K;
  Scratch scratch{workspace.cond_act_, workspace.cond_grad_, workspace.bins_};
  u = f;
  for (auto it = flow.layers.rbegin(); it != flow.layers.rend(); ++it) {
    const SplineLayer& layer = *it;
    const int i = layer.coordinate;
    // c is the same before and after the layer: rho, beta and the spline are recomputed from its output
    const Fibre fb = fibre(flow, u, i);
    if (fb.beta == 0) continue;
    const double s = u(i) / fb.rho;
    if (!(std::abs(s) < 1.0)) continue;
    conditioner(flow, layer, scratch, u);
    knots(flow, scratch, fb.beta);
    const auto D = scratch.bins.col(kSlope), y = scratch.bins.col(kKnot);
    // the bin: how many interior knot values y_1 .. y_{K-1} are <= s (y is non-decreasing)
    const double* interior = y.data() + 1;
    const int k = static_cast<int>(std::upper_bound(interior, interior + (K - 1), s) - interior);
    // A tau^2 + B tau = s - y_k in the stable form (no cancellation when A is small)
    const double d0 = D(k), d1 = D(k + 1);
    const double delta = std::max(0.0, s - y(k));
    const double qa = 0.5 * w * (d1 - d0), qb = w * d0;
    const double tau = 2.0 * delta / (qb + std::sqrt(std::max(0.0, qb * qb + 4.0 * qa * delta)));
    u(i) = fb.rho * (-1.0 + w * k + w * tau);
  }
}

}  // namespace liesvf::detail
