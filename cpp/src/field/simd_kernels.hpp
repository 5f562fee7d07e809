#pragma once
// Internal (not installed): the dense products of the field evaluator's MLP, Y = W X for a few columns, with a
// kernel chosen at run time for the CPU (AVX-512F, else AVX2 + FMA), so that the default build (x86-64 baseline,
// no -march) still uses the vector units of the machine it runs on. simd_kernels.cpp includes no Eigen header:
// it is compiled with per-function target attributes, and an Eigen template instantiated there with AVX code
// could be picked by the linker for the baseline code (ODR).
#include <cstddef>
#include <vector>

namespace liesvf::detail {

/// Y[:, j] = W X[:, j] for j < cols (1 <= cols <= kMaxGemmCols). W [M x K] as pack_weights wrote it,
/// X [K x cols] (leading dimension ldx), Y [M x cols] (ldy). Every Y(i, j) is the k-ordered chain of fused
/// multiply-adds 0 + W(i, 0) X(0, j) + ... by the same operation whatever cols is and wherever row i falls in
/// the tiling, so a column's values do not depend on how many columns are computed with it. Allocation-free.
/// `reverse` walks the row panels last to first: the result is the same (each row's chain is unchanged), but a
/// caller that alternates it reuses the end of W still in cache (a W of the cache's size, streamed in the same
/// order every time, would miss on every line under LRU).
using GemmKernel = void (*)(int cols, const double* W, std::ptrdiff_t M, std::ptrdiff_t K, const double* X,
                            std::ptrdiff_t ldx, double* Y, std::ptrdiff_t ldy, bool reverse) noexcept;
constexpr int kMaxGemmCols = 7;

/// W column-major [M x K] in the panel layout of this process's kernel (empty where simd_gemm() is nullptr).
std::vector<double> pack_weights(const double* W, std::ptrdiff_t M, std::ptrdiff_t K);

/// The kernel for this CPU, chosen once per process, or nullptr (no AVX2 + FMA, a non-x86 build, or the
/// environment variable LIESVF_GEMM=portable): the caller then uses its portable path.
GemmKernel simd_gemm() noexcept;
/// y = W x for a small W, column-major [M x K] as stored (leading dimension M, not packed): the spline flow's
/// conditioner products. Row i is the k-ordered chain of fused multiply-adds, as in GemmKernel. Allocation-free.
using GemvKernel = void (*)(const double* W, std::ptrdiff_t M, std::ptrdiff_t K, const double* x, double* y) noexcept;
/// The AVX2 + FMA GEMV (also on AVX-512 CPUs: for these sizes 4-wide packets are enough), or nullptr (no AVX2 +
/// FMA, a non-x86 build, or LIESVF_GEMM=portable). Chosen with simd_gemm, once.
GemvKernel simd_gemv() noexcept;

/// a[i] = tanh(a[i] + b[i]), i < n, to a few ulp (not correctly rounded: std::tanh gives other last bits);
/// b = nullptr: a[i] = tanh(a[i]).
using TanhKernel = void (*)(double* a, const double* b, std::ptrdiff_t n) noexcept;
/// The vectorised tanh for this CPU (AVX-512F, else AVX2 + FMA: the same bits), or nullptr (use std::tanh). Chosen
/// with simd_gemm, once.
TanhKernel simd_tanh() noexcept;

/// The tanh kernel of one instruction set ("avx512f" or "avx2+fma") where this CPU has it, else nullptr: for the
/// tests, which check each kernel the machine can run (and that the two agree bit for bit).
TanhKernel simd_tanh_of(const char* isa) noexcept;

/// "avx512f", "avx2+fma" or "portable".
const char* simd_gemm_name() noexcept;

}  // namespace liesvf::detail
