// The stable vector field evaluator: see cpp/include/liesvf/vector_field.hpp and docs/conventions.md.
#include "liesvf/vector_field.hpp"

#include <Eigen/LU>
#include <Eigen/SVD>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <exception>
#include <set>
#include <sstream>
#include <thread>

#include "liesvf/errors.hpp"
#include "liesvf/lie/lie.hpp"
#include "liesvf/safetensors.hpp"
#include "mlp_kernels.hpp"
#include "spline_flow.hpp"

namespace liesvf {

using Vector = VectorField::Vector;
using Matrix = VectorField::Matrix;
using PoseRef = VectorField::PoseRef;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kSpectralTol = 1e-9;     // sigma_max(W) <= 1 + this (the exporter divides by the exact SVD norm)
constexpr double kCertificateTol = 1e-12; // dt s L_alpha <= gamma_max + this
constexpr double kBoundTol = 1e-9;        // a spline file's bound_* entries against the recomputed certificate
constexpr int kMaxSteps = 100000;         // sanity bound: far above any useful K, keeps evaluation bounded
// Spline files (sanity bounds of the same kind; docs/conventions.md "Weight files").
constexpr int kMaxFlowLayers = 10000;
constexpr int kMaxSplineBins = 4096;
constexpr double kMaxLogSlope = 20.0;
constexpr double kMaxConditionerLipschitz = 1e6;

// The goal, pre-digested for the chart: rotation block and translation (SO2/SE2 use the top-left 2x2 / first
// two entries); for S2, R = R_b (s2::base_rotation) and p = b.
struct Frame {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
};

struct GroupInfo {
  int d, m, np, rows, cols;
  double lipschitz_alpha;
};

GroupInfo info(Group g) {
  switch (g) {
    case Group::SO2: return {1, 1, 0, 2, 2, 2.0};
    case Group::SO3: return {3, 3, 0, 3, 3, 2.0};
    case Group::SE2: return {3, 3, 2, 3, 3, 4.0};
    case Group::SE3: return {6, 6, 3, 4, 4, 6.0};
    case Group::S2: return {2, 3, 0, 3, 1, 2.0};
  }
  return {1, 1, 0, 2, 2, 2.0};
}

}  // namespace

namespace detail {
struct FieldModel {
  Group group;
  int d, m, np, rows, cols;
  Eigen::MatrixXd target;
  Frame frame;
  FlowType flow = FlowType::Euler;
  std::vector<int> hidden;  // psi's hidden widths (Euler), every conditioner's (spline)
  Vector D;   // chart_scale
  Vector f0;  // F(0): the latent equilibrium y* = D F(0) in normalised units (exactly 0 for the Euler flow)
  Vector kappa;        // latent rates K (d): y_dot = -sigma(y) K (y - y*)
  double kappa_min;    // min_i K_i: the slowest rate
  double latent_speed; // v of sigma(y) = (1 + |K (y - y*)|^2 / v^2)^-1/2; +inf: sigma = 1 (y_dot = -kappa y)
  // speed factor s(w) = exp(mid + half tanh(n(w))), w = F(u) - F(0), n a tanh MLP d -> ... -> 1 (empty: s = 1)
  std::vector<Eigen::MatrixXd> speed_W;  // speed.k.weight [out x in]
  std::vector<Eigen::VectorXd> speed_b;  // speed.k.bias [out]
  std::array<double, 2> speed_range{1.0, 1.0};
  double speed_log_mid = 0, speed_log_half = 0;
  ConditioningBounds conditioning{};
  // Euler flow (zero / empty for spline files)
  std::vector<Eigen::MatrixXd> W;  // psi.i.weight [out x in]
  std::vector<std::vector<double>> Wp;  // W packed for the SIMD GEMM (detail::pack_weights), empty without one
  std::vector<Eigen::VectorXd> b;  // psi.i.bias [out]
  Vector n0;  // N(0), subtracted so that psi(0) = 0 exactly
  double s = 0, dt = 0, gamma = 0, lipschitz_alpha = 0;
  int steps = 0;
  // spline flow (empty for Euler files)
  SplineFlow spline;
  std::map<std::string, std::string> metadata;
};
}  // namespace detail

using detail::FieldModel;
using detail::FieldKernels;

namespace {

// ---------------------------------------------------------------------------------------------------------------
// validation that does not throw (for the real-time path); the throwing API turns the result into an exception

enum class Fault { None, Shape, NonFinite, Domain };

struct Check {
  Fault fault = Fault::None;
  double error = 0;  // the deviation, for Fault::Domain
};

Check check_pose(const FieldModel& m, const PoseRef& x) noexcept {
  if (x.rows() != m.rows || x.cols() != m.cols) return {Fault::Shape, 0};
  if (!lie::all_finite(x)) return {Fault::NonFinite, 0};
  double err = 0;
  switch (m.group) {
    case Group::SO2: err = lie::rotation_error(Eigen::Matrix2d(x.topLeftCorner<2, 2>())); break;
    case Group::SO3: err = lie::rotation_error(Eigen::Matrix3d(x.topLeftCorner<3, 3>())); break;
    case Group::SE2: err = lie::rigid_error(Eigen::Matrix3d(x.topLeftCorner<3, 3>())); break;
    case Group::SE3: err = lie::rigid_error(Eigen::Matrix4d(x.topLeftCorner<4, 4>())); break;
    case Group::S2: err = std::abs(Eigen::Vector3d(x.col(0)).norm() - 1.0); break;
  }
  if (!(err <= lie::kDefaultTolerance)) return {Fault::Domain, err};
  return {};
}

const char* domain_property(Group g) {
  switch (g) {
    case Group::SO2:
    case Group::SO3: return "not a rotation (|R^T R - I|, |det R - 1|)";
    case Group::SE2:
    case Group::SE3: return "not a rigid transform (rotation block or bottom row)";
    case Group::S2: return "not a unit vector (||x| - 1|)";
  }
  return "invalid";
}

void throw_if_bad(const FieldModel& m, const Check& c, const std::string& what) {
  switch (c.fault) {
    case Fault::None: return;
    case Fault::Shape: {
      std::ostringstream os;
      os << what << ": a " << group_name(m.group) << " pose must be " << m.rows << "x" << m.cols;
      throw ShapeError(os.str());
    }
    case Fault::NonFinite: throw DomainError(what + ": contains NaN or inf");
    case Fault::Domain: {
      std::ostringstream os;
      os << what << ": " << domain_property(m.group) << " (error " << c.error << " > tolerance "
         << lie::kDefaultTolerance << ")";
      throw DomainError(os.str());
    }
  }
}

Frame make_frame(const FieldModel& m, const PoseRef& t) noexcept {
  Frame f;
  switch (m.group) {
    case Group::SO2: f.R.topLeftCorner<2, 2>() = t.topLeftCorner<2, 2>(); break;
    case Group::SO3: f.R = t.topLeftCorner<3, 3>(); break;
    case Group::SE2:
      f.R.topLeftCorner<2, 2>() = t.topLeftCorner<2, 2>();
      f.p.head<2>() = t.block<2, 1>(0, 2);
      break;
    case Group::SE3:
      f.R = t.topLeftCorner<3, 3>();
      f.p = t.block<3, 1>(0, 3);
      break;
    case Group::S2:
      f.p = t.col(0).head<3>();
      f.R = s2::base_rotation(f.p);
      break;
  }
  return f;
}

// z = chart(x) (docs/conventions.md, "The chart of a stable field").
void chart_impl(const FieldModel& m, const PoseRef& x, const Frame& f, Vector& z) noexcept {
  z.resize(m.d);
  switch (m.group) {
    case Group::SO2: {
      const Eigen::Matrix2d rel = f.R.topLeftCorner<2, 2>().transpose() * x.topLeftCorner<2, 2>();
      z(0) = so2::log(rel);
      break;
    }
    case Group::SO3: {
      const Eigen::Matrix3d rel = f.R.transpose() * x.topLeftCorner<3, 3>();
      z = so3::log(rel);
      break;
    }
    case Group::SE2: {
      const Eigen::Matrix2d RT = f.R.topLeftCorner<2, 2>().transpose();
      z.head<2>() = RT * (x.block<2, 1>(0, 2) - f.p.head<2>());
      const Eigen::Matrix2d rel = RT * x.topLeftCorner<2, 2>();
      z(2) = so2::log(rel);
      break;
    }
    case Group::SE3: {
      z.head<3>() = f.R.transpose() * (x.block<3, 1>(0, 3) - f.p);
      const Eigen::Matrix3d rel = f.R.transpose() * x.topLeftCorner<3, 3>();
      z.tail<3>() = so3::log(rel);
      break;
    }
    case Group::S2: {
      const Eigen::Vector3d p = x.col(0).head<3>();
      z = s2::log_at(f.p, p);
      break;
    }
  }
}

// The inverse chart differential: chart velocity z_dot -> public velocity (docs/conventions.md).
void differential_impl(const FieldModel& m, const Frame& f, const Vector& z, const Vector& zd, Vector& v) noexcept {
  v.resize(m.m);
  switch (m.group) {
    case Group::SO2: v(0) = zd(0); break;
    case Group::SO3: {
      const Eigen::Vector3d zr = z.head<3>();
      v = f.R * (so3::left_jacobian(zr) * zd.head<3>());
      break;
    }
    case Group::SE2:
      v.head<2>() = f.R.topLeftCorner<2, 2>() * zd.head<2>();
      v(2) = zd(2);
      break;
    case Group::SE3: {
      const Eigen::Vector3d zr = z.tail<3>();
      v.head<3>() = f.R * zd.head<3>();
      v.tail<3>() = f.R * (so3::left_jacobian(zr) * zd.tail<3>());
      break;
    }
    case Group::S2: {
      const Eigen::Vector2d zz = z.head<2>();
      v = f.R * (s2::exp_derivative(zz) * zd.head<2>());
      break;
    }
  }
}


// ---------------------------------------------------------------------------------------------------------------
// metadata parsing

const std::string& meta(const std::map<std::string, std::string>& md, const std::string& key) {
  const auto it = md.find(key);
  if (it == md.end()) throw ModelError("field: metadata '" + key + "' is missing");
  return it->second;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

template <class T>
bool parse_number(const std::string& text, T& value) {
  const std::string s = trim(text);
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, value);
  return r.ec == std::errc() && r.ptr == end;
}

long long meta_int(const std::map<std::string, std::string>& md, const std::string& key) {
  long long v = 0;
  if (!parse_number(meta(md, key), v)) throw ModelError("field: metadata '" + key + "' is not an integer");
  return v;
}

double meta_double(const std::map<std::string, std::string>& md, const std::string& key) {
  double v = 0;
  if (!parse_number(meta(md, key), v) || !std::isfinite(v))
    throw ModelError("field: metadata '" + key + "' is not a finite number");
  return v;
}

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  if (trim(s).empty()) return out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = s.find(',', start);
    out.push_back(s.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

bool close_rel(double a, double b, double rel) { return std::abs(a - b) <= rel * std::max(std::abs(a), std::abs(b)); }

// A certificate bound written in the file against the recomputed one: relative kBoundTol, but a product over many
// layers can leave the normal range (s_max^L overflows, s_min^L underflows), where an infinite bound must be
// exactly infinite and an underflowed one (0 or subnormal: few significant digits) must have underflowed in both.
bool same_bound(double file, double want) {
  if (std::isinf(file) || std::isinf(want)) return file == want;
  if (close_rel(file, want, kBoundTol)) return true;
  const double tiny = std::numeric_limits<double>::min();
  return file >= 0 && file < tiny && want >= 0 && want < tiny;
}

const Tensor& tensor_with_shape(const SafeTensors& st, const std::string& name, const std::vector<std::int64_t>& shape) {
  const Tensor& t = st.at(name);
  if (t.shape != shape) {
    std::ostringstream os;
    os << "field: tensor '" << name << "' has shape [";
    for (std::size_t i = 0; i < t.shape.size(); ++i) os << (i ? "," : "") << t.shape[i];
    os << "], expected [";
    for (std::size_t i = 0; i < shape.size(); ++i) os << (i ? "," : "") << shape[i];
    os << "]";
    throw ModelError(os.str());
  }
  if (t.dtype != Tensor::DType::F64)  // docs/conventions.md: all F64 (F32 would not keep sigma_max <= 1 + 1e-9)
    throw ModelError("field: tensor '" + name + "' is not F64");
  for (double v : t.data)
    if (!std::isfinite(v)) throw ModelError("field: tensor '" + name + "' contains NaN or inf");
  return t;
}

// The weight matrix `name` [out x in] (row-major in the file), checked against the Lipschitz certificate:
// sigma_max <= 1 + kSpectralTol.
// The matrix tensor `name` [out x in] (row-major in the file), shape- and finiteness-checked.
Eigen::MatrixXd matrix_tensor(const SafeTensors& st, const std::string& name, int out, int in) {
  const Tensor& w = tensor_with_shape(st, name, {out, in});
  Eigen::MatrixXd W(out, in);
  for (int r = 0; r < out; ++r)
    for (int c = 0; c < in; ++c) W(r, c) = w.data[static_cast<std::size_t>(r) * in + c];
  return W;
}

Eigen::MatrixXd spectrally_normalised_weight(const SafeTensors& st, const std::string& name, int out, int in) {
  Eigen::MatrixXd W = matrix_tensor(st, name, out, in);
  const double sigma = Eigen::BDCSVD<Eigen::MatrixXd>(W).singularValues()(0);  // JacobiSVD: 8 s at 512x512
  if (!(sigma <= 1.0 + kSpectralTol)) {
    std::ostringstream os;
    os.precision(17);
    os << "field: Lipschitz certificate fails: sigma_max(" << name << ") = " << sigma << " > 1";
    throw ModelError(os.str());
  }
  return W;
}

Eigen::VectorXd vector_tensor(const SafeTensors& st, const std::string& name, int size) {
  return Eigen::Map<const Eigen::VectorXd>(tensor_with_shape(st, name, {size}).data.data(), size);
}

// The file's tensors must be exactly `expected` (hint: what the metadata implies, for the message).
void check_tensor_set(const SafeTensors& st, const std::set<std::string>& expected, const std::string& hint) {
  for (const auto& kv : st.tensors())
    if (!expected.count(kv.first)) throw ModelError("field: unexpected tensor '" + kv.first + "' (" + hint + ")");
  for (const std::string& name : expected)
    if (!st.contains(name)) throw ModelError("field: tensor '" + name + "' is missing (" + hint + ")");
}

long long meta_int_in(const std::map<std::string, std::string>& md, const std::string& key, long long lo,
                      long long hi) {
  const long long v = meta_int(md, key);
  if (v < lo || v > hi)
    throw ModelError("field: " + key + " = " + std::to_string(v) + " is outside [" + std::to_string(lo) + ", " +
                     std::to_string(hi) + "]");
  return v;
}

// A finite number in [lo, hi], or in (lo, hi] when lo_open.
double meta_double_in(const std::map<std::string, std::string>& md, const std::string& key, double lo, double hi,
                      bool lo_open) {
  const double v = meta_double(md, key);
  if (!(lo_open ? v > lo : v >= lo) || !(v <= hi)) {
    std::ostringstream os;
    os << "field: " << key << " = " << meta(md, key) << " is outside " << (lo_open ? "(" : "[") << lo << ", " << hi
       << "]";
    throw ModelError(os.str());
  }
  return v;
}

std::string spline_tensor(std::size_t layer, std::size_t k, const char* what) {
  return "flow." + std::to_string(layer) + ".cond." + std::to_string(k) + "." + what;
}

}  // namespace

// ---------------------------------------------------------------------------------------------------------------
// the kernels: allocation-free, exception-free

struct detail::FieldKernels {
  using Workspace = VectorField::Workspace;

  // Workspace: jac_[k] is [H_k x (d+1)]: column 0 the activation of hidden layer k, columns 1..d its Jacobian
  // d act_k / d u (act_ is left empty). One matrix per layer so that one pass over W_k serves all d+1 columns.
  // A spline file's workspace is SplineKernels' (spline_flow.hpp).
  static void size_workspace(const FieldModel& m, Workspace& ws) {
    ws.speed_act_.clear();
    for (std::size_t k = 0; k + 1 < m.speed_W.size(); ++k) ws.speed_act_.emplace_back(Eigen::VectorXd::Zero(m.speed_W[k].rows()));
    if (m.flow == FlowType::Spline) return SplineKernels::size_workspace(m.spline, ws);
    ws.act_.clear();
    ws.jac_.clear();
    for (int h : m.hidden) ws.jac_.emplace_back(Eigen::MatrixXd::Zero(h, m.d + 1));
  }

  static bool fits(const FieldModel& m, const Workspace& ws) noexcept {
    const std::size_t speed_hidden = m.speed_W.empty() ? 0 : m.speed_W.size() - 1;
    if (ws.speed_act_.size() != speed_hidden) return false;
    for (std::size_t k = 0; k < speed_hidden; ++k)
      if (ws.speed_act_[k].size() != m.speed_W[k].rows()) return false;
    if (m.flow == FlowType::Spline) return SplineKernels::fits(m.spline, ws);
    if (!ws.act_.empty() || ws.jac_.size() != m.hidden.size()) return false;
    for (std::size_t k = 0; k < m.hidden.size(); ++k)
      if (ws.jac_[k].rows() != m.hidden[k] || ws.jac_[k].cols() != m.d + 1) return false;
    return true;
  }

  // s(w) = exp(mid + half tanh(n(w))) in speed_range, by the operations of liesvf.speed_factor.SpeedFactor;
  // w = F(u) - F(0). 1 without a speed factor.
  static double speed_factor(const FieldModel& m, Workspace& ws, const Vector& w) noexcept {
    if (m.speed_W.empty()) return 1.0;
    const std::size_t last = m.speed_W.size() - 1;
    for (std::size_t k = 0; k < last; ++k) {
      Eigen::VectorXd& a = ws.speed_act_[k];
      if (k == 0)
        a.noalias() = m.speed_W[0] * w;
      else
        a.noalias() = m.speed_W[k] * ws.speed_act_[k - 1];
      a = (a + m.speed_b[k]).array().tanh().matrix();
    }
    const double n = (last == 0 ? m.speed_W[0].row(0).dot(w) : m.speed_W[last].row(0).dot(ws.speed_act_[last - 1])) +
                     m.speed_b[last](0);
    return std::exp(m.speed_log_mid + m.speed_log_half * std::tanh(n));
  }

  // Y = W X for C columns: W column-major [M x K], X [K x C] (leading dimension ldx), Y [M x C] (ldy).
  // Replaces C matrix-vector products that each streamed W: here W is read once, in register tiles of T packets
  // of rows x C columns (2 C <= 14 accumulators: fits AVX's 16 registers, AVX-512's 32). Every Y(i, j) is the
  // k-ordered sum of W(i, k) X(k, j), by an operation that depends only on i (vector rows: pmadd; the last rows:
  // scalar), so the value column is bitwise the same whatever C is (psi(0) = 0 exactly). Allocation-free.
  template <int C>
  static void gemm_cols(const double* W, Eigen::Index M, Eigen::Index K, const double* X, Eigen::Index ldx, double* Y,
                        Eigen::Index ldy) noexcept {
    using namespace Eigen::internal;
    using P = packet_traits<double>::type;
    constexpr int S = sizeof(P) / sizeof(double);  // doubles per packet
    constexpr int T = 2;  // packets of rows per tile
    Eigen::Index i = 0;
    for (; i + T * S <= M; i += T * S) {
      P acc[T][C];
      for (int t = 0; t < T; ++t)
        for (int j = 0; j < C; ++j) acc[t][j] = pset1<P>(0.0);
      for (Eigen::Index k = 0; k < K; ++k) {
        const double* w = W + k * M + i;
        P wp[T];
        for (int t = 0; t < T; ++t) wp[t] = ploadu<P>(w + t * S);
        for (int j = 0; j < C; ++j) {
          const P x = pset1<P>(X[k + j * ldx]);
          for (int t = 0; t < T; ++t) acc[t][j] = pmadd(wp[t], x, acc[t][j]);
        }
      }
      for (int j = 0; j < C; ++j)
        for (int t = 0; t < T; ++t) pstoreu(Y + j * ldy + i + t * S, acc[t][j]);
    }
    for (; i < M; ++i) {
      double a[C] = {};
      for (Eigen::Index k = 0; k < K; ++k)
        for (int j = 0; j < C; ++j) a[j] += W[k * M + i] * X[k + j * ldx];
      for (int j = 0; j < C; ++j) Y[j * ldy + i] = a[j];
    }
  }

  // Y[:, 0:cols] = W X[:, 0:cols]. With AVX (3-operand forms, FMA: LIESVF_NATIVE) one pass over W by gemm_cols;
  // with the SSE2 baseline a column-by-column GEMV (gemm_cols' 16-register tiles lose to Eigen's GEMV there).
  // Either way column j is computed by the same operations whatever cols is.
  static void gemm(int cols, const FieldModel& m, std::size_t layer, const double* X, Eigen::Index ldx, double* Y,
                   Eigen::Index ldy, bool reverse) noexcept {
    const Eigen::MatrixXd& W = m.W[layer];
    const Eigen::Index M = W.rows(), K = W.cols();
    // The kernel for the CPU we run on (AVX-512F or AVX2 + FMA, chosen once per process: mlp_kernels.hpp) on
    // the packed weights, so that the default x86-64 build does not stay on SSE2; the compile-time paths below
    // otherwise.
    static const detail::GemmKernel simd = detail::simd_gemm();
    if (simd) return simd(cols, m.Wp[layer].data(), M, K, X, ldx, Y, ldy, reverse);
#ifdef EIGEN_VECTORIZE_AVX
    switch (cols) {
      case 1: return gemm_cols<1>(W.data(), M, K, X, ldx, Y, ldy);
      case 2: return gemm_cols<2>(W.data(), M, K, X, ldx, Y, ldy);
      case 3: return gemm_cols<3>(W.data(), M, K, X, ldx, Y, ldy);
      case 4: return gemm_cols<4>(W.data(), M, K, X, ldx, Y, ldy);
      case 5: return gemm_cols<5>(W.data(), M, K, X, ldx, Y, ldy);
      case 6: return gemm_cols<6>(W.data(), M, K, X, ldx, Y, ldy);
      default: return gemm_cols<7>(W.data(), M, K, X, ldx, Y, ldy);  // d + 1 <= kMaxDim + 1 = 7
    }
#else
    for (int j = 0; j < cols; ++j)
      Eigen::Map<Eigen::VectorXd>(Y + j * ldy, M).noalias() = W * Eigen::Map<const Eigen::VectorXd>(X + j * ldx, K);
#endif
  }

  // N(u) = W_L tanh(... tanh(W_0 u + b_0) ...) + b_L, and into *gn its Jacobian dN/du (forward mode:
  // act_k' = diag(1 - act_k^2) W_k act_{k-1}'). Each layer k >= 1 is one product W_k [act_{k-1} | act_{k-1}'];
  // the input layer computes only W_0 u, its Jacobian is diag(1 - act_0^2) W_0 directly (W_0 I would give the
  // same bits: every kernel's product with a unit vector is exact). Without the Jacobian only the first column
  // is computed, by the same operations (gemm), so N(0) - n0 is exactly 0.
  static void mlp(const FieldModel& m, Workspace& ws, const Vector& u, Vector& n, Matrix* gn) noexcept {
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
  static bool h(const FieldModel& m, Workspace& ws, const Vector& u, Vector& hv, Matrix* gh) noexcept {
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
  static void flow(const FieldModel& m, Workspace& ws, const Vector& u0, Vector& f, Matrix* J) noexcept {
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
  static bool inverse_flow(const FieldModel& m, Workspace& ws, const Vector& f, double tol, int max_iter,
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

  // z_dot = -D J_F(u)^-1 sigma K (F(u) - F(0)), u = D^-1 z (J_F is invertible: its singular values are
  // >= conditioning.sigma_min > 0).
  static void chart_velocity(const FieldModel& m, Workspace& ws, const Vector& z, Vector& zd) noexcept {
    const Vector u = z.cwiseQuotient(m.D);
    Vector f;
    Matrix J;
    flow(m, ws, u, f, &J);
    // y_dot = -s(y) sigma(y) K (y - y*) in latent units is -s sigma K (F(u) - F(0)) in normalised ones (K, D
    // diagonal)
    const Vector w = f - m.f0;
    Vector kf = m.kappa.cwiseProduct(w);
    if (std::isfinite(m.latent_speed)) {
      const double ky2 = kf.cwiseProduct(m.D).squaredNorm() / (m.latent_speed * m.latent_speed);
      kf *= 1.0 / std::sqrt(1.0 + ky2);
    }
    kf *= speed_factor(m, ws, w);  // 1 without a speed factor
    // At the equilibrium the velocity is exactly 0 whatever J_F (a valid spline file's slopes may underflow it).
    if ((kf.array() == 0.0).all()) {
      zd.setZero(m.d);
      return;
    }
    const Eigen::PartialPivLU<Matrix> lu(J);
    const Vector jw = lu.solve(kf);
    zd = -m.D.cwiseProduct(jw);
  }

  static void velocity(const FieldModel& m, Workspace& ws, const PoseRef& x, const Frame& fr, Vector& v) noexcept {
    Vector z, zd;
    chart_impl(m, x, fr, z);
    chart_velocity(m, ws, z, zd);
    differential_impl(m, fr, z, zd, v);
  }

  static void latent(const FieldModel& m, Workspace& ws, const PoseRef& x, const Frame& fr, Vector& y) noexcept {
    Vector z, f;
    chart_impl(m, x, fr, z);
    flow(m, ws, z.cwiseQuotient(m.D), f, nullptr);
    y = m.D.cwiseProduct(f - m.f0);
  }

  // --- loading --------------------------------------------------------------------------------------------
  using Metadata = std::map<std::string, std::string>;

  static std::shared_ptr<const FieldModel> build(const SafeTensors& st) {
    auto mp = std::make_shared<FieldModel>();
    FieldModel& m = *mp;
    m.metadata = st.metadata();
    const auto& md = m.metadata;

    const std::string& format = meta(md, "format");
    if (format != "liesvf-field") throw ModelError("field: metadata format is '" + format + "', not 'liesvf-field'");
    const long long version = meta_int(md, "format_version");
    if (version > kFieldFormatVersion)
      throw ModelError("field: format_version " + std::to_string(version) +
                       " is newer than this liesvf reads (" + std::to_string(kFieldFormatVersion) +
                       "); upgrade liesvf");
    if (version < 1) throw ModelError("field: invalid format_version " + std::to_string(version));
    m.flow = flow_type(md, version);

    m.group = group_from_name(meta(md, "group"));
    const GroupInfo gi = info(m.group);
    m.d = gi.d;
    m.m = gi.m;
    m.np = gi.np;
    m.rows = gi.rows;
    m.cols = gi.cols;

    const std::string& act = meta(md, "activation");
    if (act != "tanh") throw ModelError("field: activation '" + act + "' is not supported (tanh only)");

    for (const std::string& w : split_commas(meta(md, "hidden"))) {
      long long h = 0;
      if (!parse_number(w, h) || h < 1 || h > (1 << 20))
        throw ModelError("field: metadata hidden = '" + meta(md, "hidden") + "' is not a list of positive widths");
      m.hidden.push_back(static_cast<int>(h));
    }

    std::vector<double> bounds;
    const auto bit = md.find("bounds");
    const std::vector<std::string> bparts = bit == md.end() ? std::vector<std::string>{} : split_commas(bit->second);
    for (const std::string& b : bparts) {
      double v = 0;
      if (!parse_number(b, v) || !std::isfinite(v) || !(v > 0))
        throw ModelError("field: metadata bounds = '" + bit->second + "' is not a list of positive numbers");
      bounds.push_back(v);
    }
    if (static_cast<int>(bounds.size()) != m.np)
      throw ModelError(std::string("field: ") + group_name(m.group) + " needs " + std::to_string(m.np) +
                       " bounds, metadata gives " + std::to_string(bounds.size()));

    if (m.flow == FlowType::Euler) {
      read_euler_metadata(m, md, gi);
    } else {
      read_spline_metadata(m, md);
    }

    // --- tensors: exactly the documented set
    std::set<std::string> expected = {"target", "chart_scale", "kappa"};
    const bool has_speed = st.contains("latent_speed");  // optional: absent = no saturation
    if (has_speed) expected.insert("latent_speed");
    const bool has_speed_factor = st.contains("speed_range");  // optional: absent = s = 1
    if (has_speed_factor) {
      if (version < 3)
        throw ModelError("field: a speed factor (tensor speed_range) needs format_version 3, the file says " +
                         std::to_string(version));
      add_speed_tensors(st, expected);
    }
    if (m.flow == FlowType::Euler) {
      add_euler_tensors(m, expected);
      check_tensor_set(st, expected, "hidden = '" + meta(md, "hidden") + "' gives " +
                                         std::to_string(m.hidden.size() + 1) + " layers");
    } else {
      add_spline_tensors(m, expected);
      check_tensor_set(st, expected, spline_layout(m, md));
    }

    const std::vector<std::int64_t> tshape =
        m.group == Group::S2 ? std::vector<std::int64_t>{3} : std::vector<std::int64_t>{m.rows, m.cols};
    const Tensor& t = tensor_with_shape(st, "target", tshape);
    m.target.resize(m.rows, m.cols);
    for (int r = 0; r < m.rows; ++r)
      for (int c = 0; c < m.cols; ++c) m.target(r, c) = t.data[r * m.cols + c];
    const Check tc = check_pose(m, m.target);
    if (tc.fault != Fault::None) {
      try {
        throw_if_bad(m, tc, "target");
      } catch (const Error& e) {
        throw ModelError(std::string("field: ") + e.what());
      }
    }
    m.frame = make_frame(m, m.target);

    const Tensor& cs = tensor_with_shape(st, "chart_scale", {m.d});
    m.D.resize(m.d);
    for (int i = 0; i < m.d; ++i) {
      m.D(i) = cs.data[i];
      const double want = i < m.np ? bounds[i] : kPi;
      if (!(m.D(i) > 0) || !close_rel(m.D(i), want, 1e-12))
        throw ModelError("field: chart_scale[" + std::to_string(i) + "] = " + std::to_string(m.D(i)) +
                         " is not " + (i < m.np ? "the bound " : "pi ") + std::to_string(want));
    }
    // kappa: one rate for every axis ([1], the paper's y_dot = -kappa y) or one per latent axis ([d])
    {
      const auto it = st.tensors().find("kappa");
      const bool per_axis = it->second.shape == std::vector<std::int64_t>{m.d} && m.d != 1;
      const Tensor& k = tensor_with_shape(st, "kappa", {per_axis ? m.d : 1});
      m.kappa.resize(m.d);
      for (int i = 0; i < m.d; ++i) m.kappa(i) = k.data[per_axis ? i : 0];
      // The upper bound keeps -K z finite for every finite chart point (and no demonstration needs more).
      for (int i = 0; i < m.d; ++i)
        if (!(m.kappa(i) > 0) || !(m.kappa(i) <= 1e6)) throw ModelError("field: kappa must be in (0, 1e6]");
      m.kappa_min = m.kappa.minCoeff();
    }
    m.latent_speed = std::numeric_limits<double>::infinity();
    if (has_speed) {
      m.latent_speed = tensor_with_shape(st, "latent_speed", {1}).data[0];
      if (!(m.latent_speed > 0) || !std::isfinite(m.latent_speed))
        throw ModelError("field: latent_speed must be positive and finite");
    }

    if (has_speed_factor) read_speed_factor(m, st);
    if (m.flow == FlowType::Euler) {
      read_euler_weights(m, st, md);
    } else {
      check_ball_rates(m);
      read_spline_weights(m, st);
    }

    Workspace ws;
    size_workspace(m, ws);
    if (m.flow == FlowType::Euler) {
      // N(0), by the very operations N(u) uses (so that psi(0) = 0 exactly).
      m.n0.setZero(m.d);
      mlp(m, ws, Vector::Zero(m.d), m.n0, nullptr);
    }
    // F(0) by the kernel that evaluates F(u), so that the target's latent is exactly 0 (Euler: F(0) = 0 exactly).
    flow(m, ws, Vector::Zero(m.d), m.f0, nullptr);
    return mp;
  }

  // --- speed factor: speed_range [2] and speed.k.weight/bias, k = 0..n-1, a chain d -> H_0 -> ... -> 1
  static constexpr int kMaxSpeedLayers = 16;

  static int speed_layer_count(const SafeTensors& st) {
    int n = 0;
    while (n <= kMaxSpeedLayers && st.contains("speed." + std::to_string(n) + ".weight")) ++n;
    if (n == 0) throw ModelError("field: speed_range is given but tensor 'speed.0.weight' is missing");
    if (n > kMaxSpeedLayers)
      throw ModelError("field: the speed factor has more than " + std::to_string(kMaxSpeedLayers) + " layers");
    return n;
  }

  static void add_speed_tensors(const SafeTensors& st, std::set<std::string>& names) {
    names.insert("speed_range");
    const int n = speed_layer_count(st);
    for (int k = 0; k < n; ++k) {
      names.insert("speed." + std::to_string(k) + ".weight");
      names.insert("speed." + std::to_string(k) + ".bias");
    }
  }

  static void read_speed_factor(FieldModel& m, const SafeTensors& st) {
    const Tensor& r = tensor_with_shape(st, "speed_range", {2});
    const double lo = r.data[0], hi = r.data[1];
    if (!(lo > 0) || !(hi > lo) || !std::isfinite(hi))
      throw ModelError("field: speed_range must be 0 < s_min < s_max < inf");
    m.speed_range = {lo, hi};
    m.speed_log_mid = 0.5 * (std::log(lo) + std::log(hi));
    m.speed_log_half = 0.5 * (std::log(hi) - std::log(lo));
    const int n = speed_layer_count(st);
    int in = m.d;
    for (int k = 0; k < n; ++k) {
      const std::string p = "speed." + std::to_string(k);
      const auto& shape = st.at(p + ".weight").shape;
      const bool last = k == n - 1;
      if (shape.size() != 2 || shape[1] != in || (last && shape[0] != 1) || shape[0] < 1 || shape[0] > 4096)
        throw ModelError("field: tensor '" + p + ".weight' must be [" + (last ? std::string("1") : "H") + ", " +
                         std::to_string(in) + "] (H in [1, 4096]): the speed factor maps the latent (" +
                         std::to_string(m.d) + ") to one number");
      const int out = static_cast<int>(shape[0]);
      m.speed_W.push_back(matrix_tensor(st, p + ".weight", out, in));
      m.speed_b.push_back(vector_tensor(st, p + ".bias", out));
      in = out;
    }
  }

  // Metadata `flow`: absent or "euler" (every format_version), "spline" (format_version 2 on).
  static FlowType flow_type(const Metadata& md, long long version) {
    const auto it = md.find("flow");
    if (it == md.end() || it->second == "euler") return FlowType::Euler;
    if (it->second != "spline")
      throw ModelError("field: metadata flow = '" + it->second + "' is neither 'euler' nor 'spline'");
    if (version < 2)
      throw ModelError("field: a spline file (flow = spline) needs format_version 2, it says " +
                       std::to_string(version));
    return FlowType::Spline;
  }

  // --- Euler flow: steps, dt, L_alpha, psi_scale, psi.* and the gamma certificate
  static void read_euler_metadata(FieldModel& m, const Metadata& md, const GroupInfo& gi) {
    m.steps = static_cast<int>(meta_int_in(md, "steps", 1, kMaxSteps));
    m.dt = 1.0 / m.steps;
    const double dt_meta = meta_double(md, "dt");
    if (!close_rel(dt_meta, m.dt, 1e-12))
      throw ModelError("field: dt = " + meta(md, "dt") + " is not 1/steps (steps = " + std::to_string(m.steps) + ")");
    m.lipschitz_alpha = meta_double(md, "lipschitz_alpha");
    if (m.lipschitz_alpha != gi.lipschitz_alpha)
      throw ModelError("field: lipschitz_alpha = " + meta(md, "lipschitz_alpha") + ", but L_alpha is " +
                       std::to_string(gi.lipschitz_alpha) + " for " + group_name(m.group));
    meta_double(md, "gamma");  // present and a number; compared with the certificate once psi_scale is read
  }

  static void add_euler_tensors(const FieldModel& m, std::set<std::string>& names) {
    names.insert("psi_scale");
    for (std::size_t i = 0; i <= m.hidden.size(); ++i) {
      names.insert("psi." + std::to_string(i) + ".weight");
      names.insert("psi." + std::to_string(i) + ".bias");
    }
  }

  static void read_euler_weights(FieldModel& m, const SafeTensors& st, const Metadata& md) {
    m.s = tensor_with_shape(st, "psi_scale", {1}).data[0];
    if (!(m.s > 0)) throw ModelError("field: psi_scale must be > 0");
    const std::size_t L = m.hidden.size();
    for (std::size_t i = 0; i <= L; ++i) {
      const int in = i == 0 ? m.d : m.hidden[i - 1];
      const int out = i == L ? m.d : m.hidden[i];
      const std::string p = "psi." + std::to_string(i);
      Eigen::MatrixXd W = spectrally_normalised_weight(st, p + ".weight", out, in);
      m.b.push_back(vector_tensor(st, p + ".bias", out));
      m.Wp.push_back(detail::pack_weights(W.data(), W.rows(), W.cols()));
      m.W.push_back(std::move(W));
    }

    m.gamma = m.dt * m.s * m.lipschitz_alpha;
    if (!(m.gamma <= kFieldGammaMax + kCertificateTol)) {
      std::ostringstream os;
      os.precision(17);
      os << "field: Lipschitz certificate fails: dt * psi_scale * lipschitz_alpha = " << m.gamma << " > gamma_max "
         << kFieldGammaMax;
      throw ModelError(os.str());
    }
    if (!close_rel(m.gamma, meta_double(md, "gamma"), 1e-9))
      throw ModelError("field: metadata gamma = " + meta(md, "gamma") + " disagrees with dt * psi_scale * L_alpha = " +
                       std::to_string(m.gamma));
    // every step's Jacobian I + dt grad h has singular values in [1 - gamma, 1 + gamma] (dt Lip(h) <= gamma)
    const double lo = 1.0 - m.gamma, hi = 1.0 + m.gamma;
    m.conditioning = {lo, hi, std::pow(lo, m.d * m.steps), std::pow(hi, m.d * m.steps), std::pow(lo, m.steps),
                      std::pow(hi, m.steps)};
  }

  // --- spline flow: its sizes and certificate, flow.{l}.cond.{k}.*, the rates on the ball
  static void read_spline_metadata(FieldModel& m, const Metadata& md) {
    SplineFlow& sf = m.spline;
    sf.d = m.d;
    sf.np = m.np;
    sf.hidden = m.hidden;
    const int layers = static_cast<int>(meta_int_in(md, "flow_layers", 1, kMaxFlowLayers));
    sf.bins = static_cast<int>(meta_int_in(md, "spline_bins", 2, kMaxSplineBins));
    sf.log_slope = meta_double_in(md, "spline_log_slope", 0.0, kMaxLogSlope, false);
    sf.lipschitz = meta_double_in(md, "conditioner_lipschitz", 0.0, kMaxConditionerLipschitz, true);
    if (m.d == 1 && !m.hidden.empty())
      throw ModelError("field: a spline flow on " + std::string(group_name(m.group)) +
                       " (d = 1) has no conditioner network: metadata hidden must be empty, not '" +
                       meta(md, "hidden") + "'");
    sf.layers.resize(static_cast<std::size_t>(layers));
    for (int l = 0; l < layers; ++l) sf.layers[static_cast<std::size_t>(l)].coordinate = l % m.d;

    // The certificate depends on the sizes alone: the file's bound_* entries must be the recomputed ones.
    m.conditioning = spline_certificate(sf.d, sf.np, layers, sf.log_slope, sf.lipschitz);
    const ConditioningBounds& c = m.conditioning;
    const std::pair<const char*, double> certificate[] = {
        {"bound_slope_min", c.slope_min}, {"bound_slope_max", c.slope_max}, {"bound_det_min", c.det_min},
        {"bound_det_max", c.det_max},     {"bound_sigma_min", c.sigma_min}, {"bound_sigma_max", c.sigma_max}};
    for (const auto& [key, want] : certificate) {
      double written = 0;
      if (!parse_number(meta(md, key), written) || !same_bound(written, want)) {
        std::ostringstream os;
        os.precision(17);
        os << "field: metadata " << key << " = '" << meta(md, key)
           << "' disagrees with the recomputed conditioning certificate (" << want << ")";
        throw ModelError(os.str());
      }
    }
  }

  static void add_spline_tensors(const FieldModel& m, std::set<std::string>& names) {
    const SplineFlow& sf = m.spline;
    for (std::size_t l = 0; l < sf.layers.size(); ++l) {
      if (m.d == 1) {
        names.insert(spline_tensor(l, 0, "bias"));
        continue;
      }
      for (std::size_t k = 0; k <= sf.hidden.size(); ++k) {
        names.insert(spline_tensor(l, k, "weight"));
        names.insert(spline_tensor(l, k, "bias"));
      }
    }
  }

  static std::string spline_layout(const FieldModel& m, const Metadata& md) {
    const std::string L = std::to_string(m.spline.layers.size());
    if (m.d == 1) return "a spline file of d = 1 has flow.{l}.cond.0.bias for l < flow_layers = " + L + ", no psi.*";
    return "a spline file has flow.{l}.cond.{k}.weight and .bias for l < flow_layers = " + L + ", k <= " +
           std::to_string(m.hidden.size()) + " (hidden = '" + meta(md, "hidden") + "'), no psi.* or psi_scale";
  }

  static void read_spline_weights(FieldModel& m, const SafeTensors& st) {
    SplineFlow& sf = m.spline;
    const int nout = sf.bins - 1;
    const std::size_t H = sf.hidden.size();
    for (std::size_t l = 0; l < sf.layers.size(); ++l) {
      SplineLayer& layer = sf.layers[l];
      if (m.d == 1) {
        layer.b.push_back(vector_tensor(st, spline_tensor(l, 0, "bias"), nout));
        continue;
      }
      for (std::size_t k = 0; k <= H; ++k) {
        const int in = k == 0 ? m.d - 1 : sf.hidden[k - 1];
        const int out = k == H ? nout : sf.hidden[k];
        layer.W.push_back(spectrally_normalised_weight(st, spline_tensor(l, k, "weight"), out, in));
        layer.b.push_back(vector_tensor(st, spline_tensor(l, k, "bias"), out));
      }
    }
  }

  // -K (y - y*) keeps the latent ball invariant only if K is a multiple of I on its axes.
  static void check_ball_rates(const FieldModel& m) {
    for (int i = m.np + 1; i < m.d; ++i)
      if (m.kappa(i) != m.kappa(m.np)) {
        std::ostringstream os;
        os.precision(17);
        os << "field: a spline flow needs equal latent rates on the rotation axes " << m.np << ".." << m.d - 1
           << " (kappa[" << i << "] = " << m.kappa(i) << ", kappa[" << m.np << "] = " << m.kappa(m.np) << ")";
        throw ModelError(os.str());
      }
  }
};

// ---------------------------------------------------------------------------------------------------------------
// public API

const char* group_name(Group g) noexcept {
  switch (g) {
    case Group::SO2: return "SO2";
    case Group::SO3: return "SO3";
    case Group::SE2: return "SE2";
    case Group::SE3: return "SE3";
    case Group::S2: return "S2";
  }
  return "?";
}

Group group_from_name(const std::string& name) {
  for (Group g : {Group::SO2, Group::SO3, Group::SE2, Group::SE3, Group::S2})
    if (name == group_name(g)) return g;
  throw ModelError("unknown group '" + name + "' (expected SO2, SO3, SE2, SE3 or S2)");
}

VectorField::Workspace::Workspace(const VectorField& field) { FieldKernels::size_workspace(*field.m_, *this); }

VectorField::VectorField(std::shared_ptr<const FieldModel> model) : m_(std::move(model)) {}

VectorField VectorField::from_bytes(std::string_view bytes) {
  return VectorField(FieldKernels::build(SafeTensors::from_bytes(bytes)));
}

VectorField VectorField::from_bytes(const std::uint8_t* data, std::size_t size) {
  return VectorField(FieldKernels::build(SafeTensors::from_bytes(data, size)));
}

VectorField VectorField::load(const std::string& path) {
  // A NUL inside the name would silently open the file named by its prefix.
  if (path.find('\0') != std::string::npos) throw IoError("field: the path contains a NUL character");
  const SafeTensors st = SafeTensors::load(path);
  try {
    return VectorField(FieldKernels::build(st));
  } catch (const ModelError& e) {
    throw ModelError(std::string(e.what()) + " (in '" + path + "')");
  }
}

Group VectorField::group() const noexcept { return m_->group; }
int VectorField::dim() const noexcept { return m_->d; }
int VectorField::velocity_dim() const noexcept { return m_->m; }
int VectorField::position_dim() const noexcept { return m_->np; }
int VectorField::pose_rows() const noexcept { return m_->rows; }
int VectorField::pose_cols() const noexcept { return m_->cols; }
const Eigen::MatrixXd& VectorField::target() const noexcept { return m_->target; }
int VectorField::steps() const noexcept { return m_->steps; }
double VectorField::dt() const noexcept { return m_->dt; }
const std::vector<int>& VectorField::hidden() const noexcept { return m_->hidden; }
FlowType VectorField::flow_type() const noexcept { return m_->flow; }
int VectorField::flow_layers() const noexcept {
  return m_->flow == FlowType::Spline ? static_cast<int>(m_->spline.layers.size()) : m_->steps;
}
int VectorField::spline_bins() const noexcept { return m_->spline.bins; }
const ConditioningBounds& VectorField::conditioning() const noexcept { return m_->conditioning; }
double VectorField::kappa() const noexcept { return m_->kappa_min; }
const Vector& VectorField::latent_rates() const noexcept { return m_->kappa; }
double VectorField::latent_speed() const noexcept { return m_->latent_speed; }
bool VectorField::has_speed_factor() const noexcept { return !m_->speed_W.empty(); }
const std::array<double, 2>& VectorField::speed_range() const noexcept { return m_->speed_range; }
double VectorField::psi_scale() const noexcept { return m_->s; }
double VectorField::gamma() const noexcept { return m_->gamma; }
double VectorField::lipschitz_alpha() const noexcept { return m_->lipschitz_alpha; }
const Vector& VectorField::chart_scale() const noexcept { return m_->D; }
const std::map<std::string, std::string>& VectorField::metadata() const noexcept { return m_->metadata; }

void VectorField::check_workspace(const Workspace& ws) const {
  if (!FieldKernels::fits(*m_, ws)) throw ShapeError("VectorField: the workspace was made for a field of other layer sizes");
}

namespace {
Frame checked_frame(const FieldModel& m, const PoseRef& target) {
  throw_if_bad(m, check_pose(m, target), "target");
  return make_frame(m, target);
}

Vector checked_tangent(const FieldModel& m, const VectorField::VectorRef& v, const char* what) {
  if (v.size() != m.d)
    throw ShapeError(std::string(what) + ": expected " + std::to_string(m.d) + " coordinates, got " +
                     std::to_string(v.size()));
  if (!lie::all_finite(v)) throw DomainError(std::string(what) + ": contains NaN or inf");
  return Vector(v);
}
}  // namespace

Vector VectorField::chart(const PoseRef& pose) const {
  throw_if_bad(*m_, check_pose(*m_, pose), "pose");
  Vector z;
  chart_impl(*m_, pose, m_->frame, z);
  return z;
}

Vector VectorField::chart(const PoseRef& pose, const PoseRef& target) const {
  const Frame f = checked_frame(*m_, target);
  throw_if_bad(*m_, check_pose(*m_, pose), "pose");
  Vector z;
  chart_impl(*m_, pose, f, z);
  return z;
}

Vector VectorField::latent(Workspace& ws, const PoseRef& pose) const {
  check_workspace(ws);
  throw_if_bad(*m_, check_pose(*m_, pose), "pose");
  Vector y;
  FieldKernels::latent(*m_, ws, pose, m_->frame, y);
  return y;
}

Vector VectorField::latent(Workspace& ws, const PoseRef& pose, const PoseRef& target) const {
  check_workspace(ws);
  const Frame f = checked_frame(*m_, target);
  throw_if_bad(*m_, check_pose(*m_, pose), "pose");
  Vector y;
  FieldKernels::latent(*m_, ws, pose, f, y);
  return y;
}

double VectorField::potential(Workspace& ws, const PoseRef& pose) const { return 0.5 * latent(ws, pose).squaredNorm(); }

double VectorField::potential(Workspace& ws, const PoseRef& pose, const PoseRef& target) const {
  return 0.5 * latent(ws, pose, target).squaredNorm();
}

Vector VectorField::velocity(Workspace& ws, const PoseRef& pose) const {
  check_workspace(ws);
  throw_if_bad(*m_, check_pose(*m_, pose), "pose");
  Vector v;
  FieldKernels::velocity(*m_, ws, pose, m_->frame, v);
  // Finite input can still overflow (a pose ~1e308 m away): never hand out a silent inf/NaN.
  if (!v.allFinite()) throw DomainError("field: the velocity at this pose is not finite (pose too far away?)");
  return v;
}

Vector VectorField::velocity(Workspace& ws, const PoseRef& pose, const PoseRef& target) const {
  check_workspace(ws);
  const Frame f = checked_frame(*m_, target);
  throw_if_bad(*m_, check_pose(*m_, pose), "pose");
  Vector v;
  FieldKernels::velocity(*m_, ws, pose, f, v);
  // Finite input can still overflow (a pose ~1e308 m away): never hand out a silent inf/NaN.
  if (!v.allFinite()) throw DomainError("field: the velocity at this pose is not finite (pose too far away?)");
  return v;
}

Matrix VectorField::flow_jacobian(Workspace& ws, const PoseRef& pose) const {
  return flow_jacobian(ws, pose, m_->target);
}

Matrix VectorField::flow_jacobian(Workspace& ws, const PoseRef& pose, const PoseRef& target) const {
  const Vector z = chart(pose, target);
  check_workspace(ws);
  Vector f;
  Matrix J;
  FieldKernels::flow(*m_, ws, z.cwiseQuotient(m_->D), f, &J);
  return J;
}

Vector VectorField::chart_velocity(Workspace& ws, const VectorRef& z) const {
  check_workspace(ws);
  const Vector zz = checked_tangent(*m_, z, "chart_velocity: z");
  Vector zd;
  FieldKernels::chart_velocity(*m_, ws, zz, zd);
  return zd;
}

Vector VectorField::flow(Workspace& ws, const VectorRef& u, Matrix* jacobian) const {
  check_workspace(ws);
  const Vector uu = checked_tangent(*m_, u, "flow: u");
  Vector f;
  FieldKernels::flow(*m_, ws, uu, f, jacobian);
  return f;
}

Vector VectorField::inverse_flow(Workspace& ws, const VectorRef& f, double tol, int max_iter) const {
  check_workspace(ws);
  const Vector ff = checked_tangent(*m_, f, "inverse_flow: f");
  if (!(tol > 0) || max_iter < 1) throw DomainError("inverse_flow: tol must be > 0 and max_iter >= 1");
  Vector u;
  if (!FieldKernels::inverse_flow(*m_, ws, ff, tol, max_iter, u))
    throw DomainError("inverse_flow: the fixed-point iteration did not reach tol in max_iter iterations");
  return u;
}

bool VectorField::try_velocity(Workspace& ws, const PoseRef& pose, const PoseRef& target, Vector& out) const noexcept {
  if (!FieldKernels::fits(*m_, ws)) return false;
  if (check_pose(*m_, pose).fault != Fault::None || check_pose(*m_, target).fault != Fault::None) return false;
  const Frame f = make_frame(*m_, target);
  FieldKernels::velocity(*m_, ws, pose, f, out);
  return lie::all_finite(out);
}

namespace {
void evaluate_impl(const VectorField& field, const FieldModel& m, const Frame& frame, const double* poses,
                   std::size_t batch, double* out, int threads) {
  if (batch == 0) return;
  if (!poses || !out) throw ShapeError("evaluate: null buffer");
  const std::size_t per = static_cast<std::size_t>(m.rows) * m.cols;
  std::size_t n = threads > 0 ? static_cast<std::size_t>(threads) : std::max(1u, std::thread::hardware_concurrency());
  n = std::min(n, std::max<std::size_t>(1, batch / 32));  // a thread costs ~ tens of evaluations to start

  auto work = [&](std::size_t begin, std::size_t end, std::exception_ptr& err) {
    try {
      VectorField::Workspace ws(field);
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, 4, 4> x(m.rows, m.cols);
      Vector v;
      for (std::size_t i = begin; i < end; ++i) {
        const double* p = poses + i * per;
        for (int r = 0; r < m.rows; ++r)
          for (int c = 0; c < m.cols; ++c) x(r, c) = p[r * m.cols + c];
        const Check chk = check_pose(m, x);
        if (chk.fault != Fault::None) throw_if_bad(m, chk, "evaluate: pose " + std::to_string(i));
        FieldKernels::velocity(m, ws, x, frame, v);
        if (!v.allFinite())
          throw DomainError("evaluate: pose " + std::to_string(i) + ": the velocity is not finite (pose too far away?)");
        for (int j = 0; j < m.m; ++j) out[i * m.m + j] = v(j);
      }
    } catch (...) {
      err = std::current_exception();
    }
  };

  std::vector<std::exception_ptr> errors(n);
  const std::size_t chunk = (batch + n - 1) / n;
  if (n == 1) {
    work(0, batch, errors[0]);
  } else {
    std::vector<std::thread> pool;
    pool.reserve(n);
    for (std::size_t t = 0; t < n; ++t) {
      const std::size_t begin = t * chunk, end = std::min(batch, begin + chunk);
      if (begin >= end) break;
      pool.emplace_back(work, begin, end, std::ref(errors[t]));
    }
    for (std::thread& th : pool) th.join();
  }
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);  // the first chunk's: the lowest bad index
}
}  // namespace

void VectorField::evaluate(const double* poses, std::size_t batch, double* out, int threads) const {
  evaluate_impl(*this, *m_, m_->frame, poses, batch, out, threads);
}

void VectorField::evaluate(const double* poses, std::size_t batch, double* out, const PoseRef& target,
                           int threads) const {
  evaluate_impl(*this, *m_, checked_frame(*m_, target), poses, batch, out, threads);
}

// ---------------------------------------------------------------------------------------------------------------
// SE(3) adapter

namespace {
const VectorField& require_se3(const VectorField& f) {
  if (f.group() != Group::SE3)
    throw ModelError(std::string("task-space field: needs an SE3 field, got ") + group_name(f.group()));
  return f;
}
}  // namespace

SE3FieldAdapter::SE3FieldAdapter(const VectorField& field) : field_(require_se3(field)), ws_(field_), v_(6) {}

bool SE3FieldAdapter::twist(const Eigen::Matrix4d& pose, const Eigen::Matrix4d& target, Vector6d& out) noexcept {
  if (!field_.try_velocity(ws_, pose, target, v_)) return false;
  out = v_.head<6>();
  return true;
}

Eigen::Matrix4d SE3FieldAdapter::default_target() const { return field_.target(); }

// ---------------------------------------------------------------------------------------------------------------
// SE(2) adapter

namespace {
const VectorField& require_se2(const VectorField& f) {
  if (f.group() != Group::SE2)
    throw ModelError(std::string("SE2FieldAdapter: needs an SE2 field, got ") + group_name(f.group()));
  return f;
}
}  // namespace

SE2FieldAdapter::SE2FieldAdapter(const VectorField& field) : field_(require_se2(field)), ws_(field_), v_(3) {}

bool SE2FieldAdapter::project(const Eigen::Matrix4d& pose, Eigen::Matrix3d& out) noexcept {
  if (!se3::is_valid(pose)) return false;  // finite, rotation block orthonormal with det 1, bottom row 0 0 0 1
  const Eigen::Matrix3d R = pose.topLeftCorner<3, 3>();
  const double h = std::hypot(R(0, 0), R(1, 0));
  if (!(h > 1e-9)) return false;  // the tool's x axis is along z: no heading in the plane
  const double c = R(0, 0) / h, s = R(1, 0) / h;
  out << c, -s, pose(0, 3), s, c, pose(1, 3), 0.0, 0.0, 1.0;
  return true;
}

bool SE2FieldAdapter::twist(const Eigen::Matrix4d& pose, const Eigen::Matrix4d& target, Vector6d& out) noexcept {
  Eigen::Matrix3d x, h;
  if (!project(pose, x) || !project(target, h)) return false;
  if (!field_.try_velocity(ws_, x, h, v_)) return false;
  out << v_(0), v_(1), 0.0, 0.0, 0.0, v_(2);
  return true;
}

Eigen::Matrix4d SE2FieldAdapter::default_target() const {
  const Eigen::MatrixXd& t = field_.target();
  Eigen::Matrix4d H = Eigen::Matrix4d::Identity();
  H.topLeftCorner<2, 2>() = t.topLeftCorner(2, 2);
  H(0, 3) = t(0, 2);
  H(1, 3) = t(1, 2);
  return H;
}

std::shared_ptr<TaskSpaceField> make_task_field(const VectorField& field) {
  switch (field.group()) {
    case Group::SE3: return std::make_shared<SE3FieldAdapter>(field);
    case Group::SE2: return std::make_shared<SE2FieldAdapter>(field);
    default:
      throw ModelError(std::string("task-space field: needs an SE3 or SE2 field, got ") + group_name(field.group()));
  }
}

}  // namespace liesvf
