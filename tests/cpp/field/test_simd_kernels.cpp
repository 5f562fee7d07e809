// The run-time dispatched kernels of the evaluator (cpp/src/field/simd_kernels.hpp): GEMM against a long-double
// reference, a column's bits independent of how many columns are computed with it (what psi(0) = 0 exactly
// rests on), and the vectorised tanh against std::tanh in ulp. Skipped where the CPU has no such kernel.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <vector>

#include "../../../cpp/src/field/simd_kernels.hpp"

namespace {
using liesvf::detail::GemmKernel;
using liesvf::detail::kMaxGemmCols;
using liesvf::detail::simd_gemm;
using liesvf::detail::simd_tanh;
using liesvf::detail::TanhKernel;

TEST(MlpKernels, GemmMatchesALongDoubleReferenceForEveryShapeAndColumnCount) {
  const GemmKernel gemm = simd_gemm();
  if (!gemm) GTEST_SKIP() << "no SIMD GEMM on this CPU (" << liesvf::detail::simd_gemm_name() << ")";
  std::mt19937_64 rng(7);
  std::normal_distribution<double> N(0.0, 1.0);
  for (std::ptrdiff_t M : {1, 3, 4, 5, 7, 8, 9, 15, 16, 17, 31, 32, 33, 64, 100, 512}) {
    for (std::ptrdiff_t K : {1, 2, 6, 13, 32, 64}) {
      const std::ptrdiff_t ldx = K + 3, ldy = M + 2;  // leading dimensions larger than the sizes
      std::vector<double> W(M * K), X(ldx * kMaxGemmCols), Y(ldy * kMaxGemmCols, -7.0), Y1(ldy, -7.0);
      for (double& w : W) w = N(rng);
      for (double& x : X) x = N(rng);
      const std::vector<double> Wp = liesvf::detail::pack_weights(W.data(), M, K);
      for (int cols = 1; cols <= kMaxGemmCols; ++cols) {
        std::fill(Y.begin(), Y.end(), -7.0);
        gemm(cols, Wp.data(), M, K, X.data(), ldx, Y.data(), ldy, cols % 2 == 0);
        for (int j = 0; j < kMaxGemmCols; ++j)
          for (std::ptrdiff_t i = 0; i < ldy; ++i) {
            if (j >= cols || i >= M) {
              EXPECT_EQ(Y[j * ldy + i], -7.0) << "wrote outside Y: M " << M << " K " << K << " cols " << cols;
              continue;
            }
            long double ref = 0, mag = 0;
            for (std::ptrdiff_t k = 0; k < K; ++k) {
              ref += static_cast<long double>(W[k * M + i]) * X[k + j * ldx];
              mag += std::fabs(static_cast<long double>(W[k * M + i]) * X[k + j * ldx]);
            }
            ASSERT_LE(std::fabs(static_cast<double>(Y[j * ldy + i] - ref)), 4 * K * 1.2e-16 * static_cast<double>(mag))
                << "M " << M << " K " << K << " cols " << cols << " (" << i << ", " << j << ")";
          }
      }
      // Column 0 alone gives the same bits as column 0 of any wider product, in either panel order.
      gemm(1, Wp.data(), M, K, X.data(), ldx, Y1.data(), ldy, false);
      gemm(kMaxGemmCols, Wp.data(), M, K, X.data(), ldx, Y.data(), ldy, true);
      for (std::ptrdiff_t i = 0; i < M; ++i) ASSERT_EQ(std::memcmp(&Y1[i], &Y[i], sizeof(double)), 0) << M << " " << K;
    }
  }
}

// The spline flow's GEMV: against a long-double reference for every row count (full 16-row blocks, every tail),
// nothing written past y, and the same bits as the one-column GEMM (the same per-row FMA chain).
TEST(MlpKernels, GemvMatchesALongDoubleReferenceAndTheOneColumnGemm) {
  const liesvf::detail::GemvKernel gemv = liesvf::detail::simd_gemv();
  if (!gemv) GTEST_SKIP() << "no SIMD GEMV on this CPU (" << liesvf::detail::simd_gemm_name() << ")";
  const GemmKernel gemm = simd_gemm();
  std::mt19937_64 rng(9);
  std::normal_distribution<double> N(0.0, 1.0);
  for (std::ptrdiff_t M = 1; M <= 40; ++M) {
    for (std::ptrdiff_t K : {1, 2, 5, 15, 32}) {
      std::vector<double> W(M * K), x(K), y(M + 5, -7.0), y1(M, -7.0);
      for (double& w : W) w = N(rng);
      for (double& v : x) v = N(rng);
      gemv(W.data(), M, K, x.data(), y.data());
      for (std::ptrdiff_t i = M; i < M + 5; ++i) EXPECT_EQ(y[i], -7.0) << "wrote past y: M " << M << " K " << K;
      for (std::ptrdiff_t i = 0; i < M; ++i) {
        long double ref = 0, mag = 0;
        for (std::ptrdiff_t k = 0; k < K; ++k) {
          ref += static_cast<long double>(W[k * M + i]) * x[k];
          mag += std::fabs(static_cast<long double>(W[k * M + i]) * x[k]);
        }
        ASSERT_LE(std::fabs(static_cast<double>(y[i] - ref)), 4 * K * 1.2e-16 * static_cast<double>(mag))
            << "M " << M << " K " << K << " row " << i;
      }
      if (!gemm) continue;
      const std::vector<double> Wp = liesvf::detail::pack_weights(W.data(), M, K);
      gemm(1, Wp.data(), M, K, x.data(), K, y1.data(), M, false);
      EXPECT_EQ(std::memcmp(y.data(), y1.data(), M * sizeof(double)), 0) << "M " << M << " K " << K;
    }
  }
}

double ulp_error(double got, double want) {
  if (got == want) return 0;
  const double ulp = std::nextafter(std::fabs(want), std::numeric_limits<double>::infinity()) - std::fabs(want);
  return std::fabs(got - want) / ulp;
}

void expect_tanh_within_four_ulp(const TanhKernel th) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> expo(-30.0, 1.5), unit(0.0, 1.0);
  const std::size_t n = 1 << 20;
  std::vector<double> a(n), b(n), x(n);
  for (std::size_t i = 0; i < n; ++i) {
    double v;
    if (i % 4 == 0) v = 25.0 * unit(rng);                    // uniform on [0, 25]: the range and the saturation
    else v = std::pow(10.0, expo(rng));                       // log-uniform 1e-30 .. 30: tiny arguments
    if (i % 2) v = -v;
    a[i] = v;
    b[i] = (i % 3 == 0) ? 0.0 : 0.125 * (unit(rng) - 0.5);    // a bias, added before the tanh
    x[i] = a[i] + b[i];
  }
  th(a.data(), b.data(), static_cast<std::ptrdiff_t>(n));
  double worst = 0, worst_x = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const double e = ulp_error(a[i], std::tanh(x[i]));
    if (e > worst) worst = e, worst_x = x[i];
  }
  EXPECT_LE(worst, 4.0) << "at x = " << worst_x;
  std::printf("worst error over %zu arguments: %.2f ulp at x = %.17g\n", n, worst, worst_x);

  const double inf = std::numeric_limits<double>::infinity(), nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<double> s = {0.0, -0.0, inf, -inf, nan, 4.9e-324, -4.9e-324, 1e-310, 19.0, 19.5, 20.0, 20.5, 700, -1e300};
  std::vector<double> zero(s.size(), -0.0), in = s;  // x + (-0) = x for every x, -0 included
  th(s.data(), zero.data(), static_cast<std::ptrdiff_t>(s.size()));
  for (std::size_t i = 0; i < s.size(); ++i) {
    const double want = std::tanh(in[i]);
    if (std::isnan(want)) {
      EXPECT_TRUE(std::isnan(s[i]));
      continue;
    }
    EXPECT_EQ(std::signbit(s[i]), std::signbit(want)) << in[i];
    EXPECT_LE(ulp_error(s[i], want), 1.0) << in[i];
  }
  // Every tail length (masked lanes) gives the same values as the full packets; no bias (nullptr) is a bias of -0.
  for (std::ptrdiff_t len = 1; len <= 17; ++len) {
    std::vector<double> p(x.begin(), x.begin() + len), q(p), z(len, -0.0), r(p);
    th(p.data(), z.data(), len);
    th(r.data(), nullptr, len);
    for (std::ptrdiff_t i = 0; i < len; ++i) EXPECT_LE(ulp_error(p[i], std::tanh(q[i])), 4.0);
    EXPECT_EQ(std::memcmp(p.data(), r.data(), len * sizeof(double)), 0) << len;
  }
}

TEST(MlpKernels, VectorisedTanhIsWithinFourUlpOfStdTanhAndExactAtTheSpecialValues) {
  int tested = 0;
  for (const char* isa : {"avx512f", "avx2+fma"}) {
    const TanhKernel th = liesvf::detail::simd_tanh_of(isa);
    if (!th) continue;
    SCOPED_TRACE(isa);
    expect_tanh_within_four_ulp(th);
    ++tested;
  }
  if (tested == 0) GTEST_SKIP() << "no vectorised tanh on this CPU (" << liesvf::detail::simd_gemm_name() << ")";
  EXPECT_NE(simd_tanh(), nullptr) << "a kernel runs here, but the dispatch chose none";
}

// The AVX2 kernel repeats the AVX-512 one's operations: on a CPU with both they agree bit for bit, so a field's
// values do not depend on which of the two a machine picks.
TEST(MlpKernels, Avx2AndAvx512TanhGiveTheSameBits) {
  const TanhKernel a512 = liesvf::detail::simd_tanh_of("avx512f"), a2 = liesvf::detail::simd_tanh_of("avx2+fma");
  if (!a512 || !a2) GTEST_SKIP() << "this CPU lacks AVX-512F or AVX2";
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> unit(-25.0, 25.0);
  const std::ptrdiff_t n = 1 << 16;
  std::vector<double> x(n), y, zero(n, 0.0);
  for (double& v : x) v = unit(rng) * std::pow(10.0, -10.0 * std::fabs(unit(rng)) / 25.0);
  y = x;
  a512(x.data(), zero.data(), n);
  a2(y.data(), zero.data(), n);
  EXPECT_EQ(std::memcmp(x.data(), y.data(), n * sizeof(double)), 0);
}

}  // namespace
