// Run-time dispatched GEMM kernels of the field evaluator (simd_kernels.hpp). No Eigen here (see the header).
#include "simd_kernels.hpp"

#include <cstdlib>
#include <cstring>
#include <vector>

#if (defined(__x86_64__) || defined(__i386__)) && (defined(__GNUC__) || defined(__clang__))
#define LIESVF_GEMM_X86 1
// GCC 12 warns "may be used uninitialized" inside its own AVX-512 headers (the unmasked forms pass an
// undefined source operand): a false positive of the headers, not of this code.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <immintrin.h>
#endif

namespace liesvf::detail {

#ifdef LIESVF_GEMM_X86
namespace {

using Idx = std::ptrdiff_t;

// Packed weights (pack_weights): panels of R consecutive rows, panel p holding W(pR + r, k) at p R K + k R + r,
// rows past M zero. A tile then reads its panel front to back (one stream the hardware prefetcher follows)
// instead of R-row slivers 8 M bytes apart (one page per column for M = 512); the zero rows only feed
// accumulators whose stores are masked off.

// --- AVX2 + FMA: packets of 4 doubles, 16 registers, panels of 8 rows --------------------------------------------
// Rows [i0 + 4 t0, i0 + 4 (t0 + T)) of panel P x C columns (C <= 6: T = 2, 12 accumulators + 2 W packets + 1
// broadcast fit the 16 registers; C = 7: two passes of T = 1). `valid` = rows of the panel below M.
template <int C, int T>
__attribute__((target("avx2,fma"))) inline void tile_avx2(const double* P, Idx i0, int t0, int valid, Idx K,
                                                          const double* X, Idx ldx, double* Y, Idx ldy) noexcept {
  __m256d acc[T][C];
  for (int t = 0; t < T; ++t)
    for (int j = 0; j < C; ++j) acc[t][j] = _mm256_setzero_pd();
  for (Idx k = 0; k < K; ++k) {
    const double* w = P + k * 8 + 4 * t0;
    __m256d wp[T];
    for (int t = 0; t < T; ++t) wp[t] = _mm256_loadu_pd(w + 4 * t);
    for (int j = 0; j < C; ++j) {
      const __m256d x = _mm256_broadcast_sd(X + k + j * ldx);
      for (int t = 0; t < T; ++t) acc[t][j] = _mm256_fmadd_pd(wp[t], x, acc[t][j]);
    }
  }
  for (int t = 0; t < T; ++t) {
    const int r0 = 4 * (t0 + t), n = valid - r0;  // valid rows in this packet
    if (n <= 0) continue;
    double* y = Y + i0 + r0;
    if (n >= 4) {
      for (int j = 0; j < C; ++j) _mm256_storeu_pd(y + j * ldy, acc[t][j]);
    } else {
      const __m256i mask = _mm256_setr_epi64x(-1, n > 1 ? -1 : 0, n > 2 ? -1 : 0, 0);
      for (int j = 0; j < C; ++j) _mm256_maskstore_pd(y + j * ldy, mask, acc[t][j]);
    }
  }
}

template <int C>
__attribute__((target("avx2,fma"))) void gemm_avx2_c(const double* Wp, Idx M, Idx K, const double* X, Idx ldx,
                                                     double* Y, Idx ldy, bool reverse) noexcept {
  const Idx panels = (M + 7) / 8;
  for (Idx p = 0; p < panels; ++p) {
    const Idx i = 8 * (reverse ? panels - 1 - p : p);
    const double* P = Wp + i * K;
    const int valid = static_cast<int>(M - i < 8 ? M - i : 8);
    if constexpr (C <= 6) {
      tile_avx2<C, 2>(P, i, 0, valid, K, X, ldx, Y, ldy);
    } else {
      tile_avx2<C, 1>(P, i, 0, valid, K, X, ldx, Y, ldy);
      if (valid > 4) tile_avx2<C, 1>(P, i, 1, valid, K, X, ldx, Y, ldy);
    }
  }
}

__attribute__((target("avx2,fma"))) void gemm_avx2(int cols, const double* W, Idx M, Idx K, const double* X, Idx ldx,
                                                   double* Y, Idx ldy, bool reverse) noexcept {
  switch (cols) {
    case 1: return gemm_avx2_c<1>(W, M, K, X, ldx, Y, ldy, reverse);
    case 2: return gemm_avx2_c<2>(W, M, K, X, ldx, Y, ldy, reverse);
    case 3: return gemm_avx2_c<3>(W, M, K, X, ldx, Y, ldy, reverse);
    case 4: return gemm_avx2_c<4>(W, M, K, X, ldx, Y, ldy, reverse);
    case 5: return gemm_avx2_c<5>(W, M, K, X, ldx, Y, ldy, reverse);
    case 6: return gemm_avx2_c<6>(W, M, K, X, ldx, Y, ldy, reverse);
    default: return gemm_avx2_c<7>(W, M, K, X, ldx, Y, ldy, reverse);
  }
}

// --- AVX-512F: packets of 8 doubles, 32 registers, panels of 16 rows (2 packets x 7 columns = 14 accumulators) ----
template <int C>
__attribute__((target("avx512f"))) void gemm_avx512_c(const double* Wp, Idx M, Idx K, const double* X, Idx ldx,
                                                      double* Y, Idx ldy, bool reverse) noexcept {
  const Idx panels = (M + 15) / 16;
  for (Idx p = 0; p < panels; ++p) {
    const Idx i = 16 * (reverse ? panels - 1 - p : p);
    const double* P = Wp + i * K;
    const int valid = static_cast<int>(M - i < 16 ? M - i : 16);
    __m512d acc[2][C];
    for (int t = 0; t < 2; ++t)
      for (int j = 0; j < C; ++j) acc[t][j] = _mm512_setzero_pd();
    if (valid > 8) {
      for (Idx k = 0; k < K; ++k) {
        const __m512d w0 = _mm512_loadu_pd(P + k * 16), w1 = _mm512_loadu_pd(P + k * 16 + 8);
        for (int j = 0; j < C; ++j) {
          const __m512d x = _mm512_set1_pd(X[k + j * ldx]);
          acc[0][j] = _mm512_fmadd_pd(w0, x, acc[0][j]);
          acc[1][j] = _mm512_fmadd_pd(w1, x, acc[1][j]);
        }
      }
    } else {
      for (Idx k = 0; k < K; ++k) {
        const __m512d w0 = _mm512_loadu_pd(P + k * 16);
        for (int j = 0; j < C; ++j) acc[0][j] = _mm512_fmadd_pd(w0, _mm512_set1_pd(X[k + j * ldx]), acc[0][j]);
      }
    }
    for (int t = 0; t < 2; ++t) {
      const int n = valid - 8 * t;
      if (n <= 0) continue;
      double* y = Y + i + 8 * t;
      if (n >= 8) {
        for (int j = 0; j < C; ++j) _mm512_storeu_pd(y + j * ldy, acc[t][j]);
      } else {
        const __mmask8 mask = static_cast<__mmask8>((1u << n) - 1u);
        for (int j = 0; j < C; ++j) _mm512_mask_storeu_pd(y + j * ldy, mask, acc[t][j]);
      }
    }
  }
}

__attribute__((target("avx512f"))) void gemm_avx512(int cols, const double* W, Idx M, Idx K, const double* X,
                                                    Idx ldx, double* Y, Idx ldy, bool reverse) noexcept {
  switch (cols) {
    case 1: return gemm_avx512_c<1>(W, M, K, X, ldx, Y, ldy, reverse);
    case 2: return gemm_avx512_c<2>(W, M, K, X, ldx, Y, ldy, reverse);
    case 3: return gemm_avx512_c<3>(W, M, K, X, ldx, Y, ldy, reverse);
    case 4: return gemm_avx512_c<4>(W, M, K, X, ldx, Y, ldy, reverse);
    case 5: return gemm_avx512_c<5>(W, M, K, X, ldx, Y, ldy, reverse);
    case 6: return gemm_avx512_c<6>(W, M, K, X, ldx, Y, ldy, reverse);
    default: return gemm_avx512_c<7>(W, M, K, X, ldx, Y, ldy, reverse);
  }
}

// y = W x, W column-major [M x K] unpacked (leading dimension M), for small M and K (the spline flow's
// conditioners): 16 rows at a time in 4 independent FMA chains (the one-column GEMM has 2, and waits on their
// latency), a masked tail. Row i is the k-ordered FMA chain 0 + W(i, 0) x(0) + ..., as in the GEMM kernel.
template <int NP>
__attribute__((target("avx2,fma"))) inline void gemv_rows_avx2(const double* W, Idx M, Idx K, const double* x,
                                                              double* y, int last) noexcept {
  // NP packets of 4 rows from W's first row; the last packet has `last` (1..4) valid rows
  const __m256i mask = _mm256_setr_epi64x(-1, last > 1 ? -1 : 0, last > 2 ? -1 : 0, last > 3 ? -1 : 0);
  __m256d acc[NP];
  for (int p = 0; p < NP; ++p) acc[p] = _mm256_setzero_pd();
  for (Idx k = 0; k < K; ++k) {
    const double* w = W + k * M;
    const __m256d xk = _mm256_broadcast_sd(x + k);
    for (int p = 0; p < NP - 1; ++p) acc[p] = _mm256_fmadd_pd(_mm256_loadu_pd(w + 4 * p), xk, acc[p]);
    acc[NP - 1] = _mm256_fmadd_pd(_mm256_maskload_pd(w + 4 * (NP - 1), mask), xk, acc[NP - 1]);
  }
  for (int p = 0; p < NP - 1; ++p) _mm256_storeu_pd(y + 4 * p, acc[p]);
  _mm256_maskstore_pd(y + 4 * (NP - 1), mask, acc[NP - 1]);
}

__attribute__((target("avx2,fma"))) void gemv_avx2(const double* W, Idx M, Idx K, const double* x,
                                                   double* y) noexcept {
  Idx i = 0;
  for (; i + 16 <= M; i += 16) gemv_rows_avx2<4>(W + i, M, K, x, y + i, 4);
  const Idx rest = M - i;
  if (rest <= 0) return;
  const int last = static_cast<int>(rest - 4 * ((rest - 1) / 4));
  switch ((rest + 3) / 4) {
    case 1: return gemv_rows_avx2<1>(W + i, M, K, x, y + i, last);
    case 2: return gemv_rows_avx2<2>(W + i, M, K, x, y + i, last);
    case 3: return gemv_rows_avx2<3>(W + i, M, K, x, y + i, last);
    default: return gemv_rows_avx2<4>(W + i, M, K, x, y + i, last);
  }
}

// q(r) of expm1(r) = r + r^2 q(r): the Taylor coefficients 1/13! .. 1/2, highest first (Horner), for both tanh kernels.
constexpr double kExpm1Taylor[12] = {1.0 / 6227020800.0, 1.0 / 479001600.0, 1.0 / 39916800.0, 1.0 / 3628800.0,
                                     1.0 / 362880.0,     1.0 / 40320.0,     1.0 / 5040.0,     1.0 / 720.0,
                                     1.0 / 120.0,        1.0 / 24.0,        1.0 / 6.0,        0.5};

// tanh(a + b), 8 lanes: tanh(t) = E / (E + 2), E = expm1(2 t), t = |a + b| clamped to 20 (tanh(20) rounds to
// 1), sign restored by copysign (tanh(-0) = -0), NaN propagated. expm1(y), y in [0, 40]: y = k ln2 + r,
// |r| <= ln2 / 2 (Cody-Waite with FMA), expm1(r) = r + r^2 q(r) with q the Taylor polynomial to r^13 (truncation
// < 2e-17 relative), expm1(y) = 2^k expm1(r) + (2^k - 1) (both exact scalings, one rounding). No cancellation
// anywhere for t > 0 except the last sum at k = 1, r < 0 (factor < 2.5): a few ulp in all (tests: <= 4 ulp).
__attribute__((target("avx512f"))) inline __m512d tanh8(__m512d x) noexcept {
  const __m512d sign_mask = _mm512_castsi512_pd(_mm512_set1_epi64(static_cast<long long>(0x8000000000000000ULL)));
  const __m512d t = _mm512_min_pd(_mm512_castsi512_pd(_mm512_andnot_si512(_mm512_castpd_si512(sign_mask),
                                                                          _mm512_castpd_si512(x))),
                                  _mm512_set1_pd(20.0));
  const __m512d y = _mm512_add_pd(t, t);
  const __m512d k = _mm512_roundscale_pd(_mm512_mul_pd(y, _mm512_set1_pd(1.4426950408889634)),
                                         _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m512d r = _mm512_fnmadd_pd(k, _mm512_set1_pd(0.6931471805599453), y);  // ln2 hi (nearest double)
  r = _mm512_fnmadd_pd(k, _mm512_set1_pd(2.3190468138462996e-17), r);        // ln2 - hi
  __m512d q = _mm512_set1_pd(kExpm1Taylor[0]);
  for (int i = 1; i < 12; ++i) q = _mm512_fmadd_pd(q, r, _mm512_set1_pd(kExpm1Taylor[i]));
  const __m512d em = _mm512_fmadd_pd(_mm512_mul_pd(r, r), q, r);  // expm1(r)
  const __m512d one = _mm512_set1_pd(1.0);
  const __m512d E = _mm512_add_pd(_mm512_scalef_pd(em, k), _mm512_sub_pd(_mm512_scalef_pd(one, k), one));
  const __m512d th = _mm512_div_pd(E, _mm512_add_pd(E, _mm512_set1_pd(2.0)));
  // copysign(th, x); NaN lanes: x itself
  const __m512d res = _mm512_castsi512_pd(_mm512_or_si512(_mm512_castpd_si512(th),
                                                          _mm512_and_si512(_mm512_castpd_si512(x),
                                                                           _mm512_castpd_si512(sign_mask))));
  const __mmask8 nan = _mm512_cmp_pd_mask(x, x, _CMP_UNORD_Q);
  return _mm512_mask_blend_pd(nan, res, x);
}

// b = nullptr: no bias (-0 is added: x + -0 = x exactly)
__attribute__((target("avx512f"))) void tanh_bias_avx512(double* a, const double* b, Idx n) noexcept {
  const __m512d none = _mm512_set1_pd(-0.0);
  Idx i = 0;
  for (; i + 8 <= n; i += 8)
    _mm512_storeu_pd(a + i, tanh8(_mm512_add_pd(_mm512_loadu_pd(a + i), b ? _mm512_loadu_pd(b + i) : none)));
  if (i < n) {
    const __mmask8 m = static_cast<__mmask8>((1u << (n - i)) - 1u);
    const __m512d bias = b ? _mm512_mask_loadu_pd(none, m, b + i) : none;
    _mm512_mask_storeu_pd(a + i, m, tanh8(_mm512_add_pd(_mm512_maskz_loadu_pd(m, a + i), bias)));
  }
}

// tanh8's operations on 4 lanes (AVX2 + FMA), in the same order: every IEEE operation is the same and 2^k is
// built exactly from the exponent bits (k is an integer in [0, 58]), so it gives tanh8's bits lane for lane.
__attribute__((target("avx2,fma"))) inline __m256d tanh4(__m256d x) noexcept {
  const __m256d sign_mask = _mm256_set1_pd(-0.0);
  const __m256d t = _mm256_min_pd(_mm256_andnot_pd(sign_mask, x), _mm256_set1_pd(20.0));
  const __m256d y = _mm256_add_pd(t, t);
  const __m256d k = _mm256_round_pd(_mm256_mul_pd(y, _mm256_set1_pd(1.4426950408889634)),
                                    _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC);
  __m256d r = _mm256_fnmadd_pd(k, _mm256_set1_pd(0.6931471805599453), y);
  r = _mm256_fnmadd_pd(k, _mm256_set1_pd(2.3190468138462996e-17), r);
  __m256d q = _mm256_set1_pd(kExpm1Taylor[0]);
  for (int i = 1; i < 12; ++i) q = _mm256_fmadd_pd(q, r, _mm256_set1_pd(kExpm1Taylor[i]));
  const __m256d em = _mm256_fmadd_pd(_mm256_mul_pd(r, r), q, r);  // expm1(r)
  // 2^k: k + (2^52 + 1023) holds 1023 + k in its low mantissa bits; shifted into the exponent field
  const __m256d two_k = _mm256_castsi256_pd(
      _mm256_slli_epi64(_mm256_castpd_si256(_mm256_add_pd(k, _mm256_set1_pd(4503599627371519.0))), 52));
  const __m256d one = _mm256_set1_pd(1.0);
  const __m256d E = _mm256_add_pd(_mm256_mul_pd(em, two_k), _mm256_sub_pd(two_k, one));
  const __m256d th = _mm256_div_pd(E, _mm256_add_pd(E, _mm256_set1_pd(2.0)));
  const __m256d res = _mm256_or_pd(th, _mm256_and_pd(x, sign_mask));
  return _mm256_blendv_pd(res, x, _mm256_cmp_pd(x, x, _CMP_UNORD_Q));
}

// b = nullptr: no bias (-0 is added: x + -0 = x exactly)
__attribute__((target("avx2,fma"))) void tanh_bias_avx2(double* a, const double* b, Idx n) noexcept {
  const __m256d none = _mm256_set1_pd(-0.0);
  Idx i = 0;
  for (; i + 4 <= n; i += 4)
    _mm256_storeu_pd(a + i, tanh4(_mm256_add_pd(_mm256_loadu_pd(a + i), b ? _mm256_loadu_pd(b + i) : none)));
  if (i < n) {
    const Idx m = n - i;
    const __m256i mask = _mm256_setr_epi64x(-1, m > 1 ? -1 : 0, m > 2 ? -1 : 0, 0);
    const __m256d v = _mm256_add_pd(_mm256_maskload_pd(a + i, mask), b ? _mm256_maskload_pd(b + i, mask) : none);
    _mm256_maskstore_pd(a + i, mask, tanh4(v));
  }
}

struct Choice {
  GemmKernel kernel;
  const char* name;
  TanhKernel tanh;
  int panel;  // rows per packed panel
  GemvKernel gemv;
};

bool has_avx512f() noexcept {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx512f");
}
bool has_avx2_fma() noexcept {
  __builtin_cpu_init();
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
}

Choice choose() noexcept {
  const char* env = std::getenv("LIESVF_GEMM");  // "portable", "avx2" (skip AVX-512), unset: the best
  const bool portable = env && std::strcmp(env, "portable") == 0;
  const bool no512 = env && std::strcmp(env, "avx2") == 0;
  if (portable) return {nullptr, "portable", nullptr, 1, nullptr};
  if (!no512 && has_avx512f()) return {gemm_avx512, "avx512f", tanh_bias_avx512, 16, gemv_avx2};
  if (has_avx2_fma()) return {gemm_avx2, "avx2+fma", tanh_bias_avx2, 8, gemv_avx2};
  return {nullptr, "portable", nullptr, 1, nullptr};
}

const Choice& choice() noexcept {
  static const Choice c = choose();
  return c;
}

}  // namespace

GemmKernel simd_gemm() noexcept { return choice().kernel; }
TanhKernel simd_tanh() noexcept { return choice().tanh; }
GemvKernel simd_gemv() noexcept { return choice().gemv; }
TanhKernel simd_tanh_of(const char* isa) noexcept {
  if (std::strcmp(isa, "avx512f") == 0 && has_avx512f()) return tanh_bias_avx512;
  if (std::strcmp(isa, "avx2+fma") == 0 && has_avx2_fma()) return tanh_bias_avx2;
  return nullptr;
}

std::vector<double> pack_weights(const double* W, std::ptrdiff_t M, std::ptrdiff_t K) {
  const std::ptrdiff_t R = choice().panel, panels = (M + R - 1) / R;
  std::vector<double> out(static_cast<std::size_t>(panels * R * K), 0.0);
  for (std::ptrdiff_t i = 0; i < M; ++i)
    for (std::ptrdiff_t k = 0; k < K; ++k) out[static_cast<std::size_t>((i / R) * R * K + k * R + i % R)] = W[k * M + i];
  return out;
}
const char* simd_gemm_name() noexcept { return choice().name; }

#else

GemmKernel simd_gemm() noexcept { return nullptr; }
TanhKernel simd_tanh() noexcept { return nullptr; }
GemvKernel simd_gemv() noexcept { return nullptr; }
TanhKernel simd_tanh_of(const char*) noexcept { return nullptr; }
std::vector<double> pack_weights(const double*, std::ptrdiff_t, std::ptrdiff_t) { return {}; }
const char* simd_gemm_name() noexcept { return "portable"; }

#endif

}  // namespace liesvf::detail
