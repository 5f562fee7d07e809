// The MLP's dense products Y = W X (FieldKernels::gemm): the run-time dispatched kernel of simd_kernels.cpp on
// the packed weights where the CPU has one, else the compile-time Eigen-packet kernel gemm_cols (AVX builds) or a
// column-by-column GEMV. All SIMD code of the evaluator is here and in simd_kernels.{hpp,cpp}; this file is apart
// from simd_kernels.cpp because it uses Eigen, which that one must not (see simd_kernels.hpp).
#include <Eigen/Core>

#include "field_kernels.hpp"
#include "simd_kernels.hpp"

namespace liesvf::detail {

namespace {

// Y = W X for C columns: W column-major [M x K], X [K x C] (leading dimension ldx), Y [M x C] (ldy).
// Replaces C matrix-vector products that each streamed W: here W is read once, in register tiles of T packets
// of rows x C columns (2 C <= 14 accumulators: fits AVX's 16 registers, AVX-512's 32). Every Y(i, j) is the
// k-ordered sum of W(i, k) X(k, j), by an operation that depends only on i (vector rows: pmadd; the last rows:
// scalar), so the value column is bitwise the same whatever C is (psi(0) = 0 exactly). Allocation-free.
template <int C>
void gemm_cols(const double* W, Eigen::Index M, Eigen::Index K, const double* X, Eigen::Index ldx, double* Y,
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

}  // namespace

// Y[:, 0:cols] = W X[:, 0:cols]. With AVX (3-operand forms, FMA: LIESVF_NATIVE) one pass over W by gemm_cols;
// with the SSE2 baseline a column-by-column GEMV (gemm_cols' 16-register tiles lose to Eigen's GEMV there).
// Either way column j is computed by the same operations whatever cols is.
void FieldKernels::gemm(int cols, const FieldModel& m, std::size_t layer, const double* X, Eigen::Index ldx, double* Y,
                        Eigen::Index ldy, bool reverse) noexcept {
  const Eigen::MatrixXd& W = m.W[layer];
  const Eigen::Index M = W.rows(), K = W.cols();
  // The kernel for the CPU we run on (AVX-512F or AVX2 + FMA, chosen once per process: simd_kernels.hpp) on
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

}  // namespace liesvf::detail
