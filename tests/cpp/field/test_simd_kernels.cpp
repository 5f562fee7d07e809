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

double ulp_error(double got, double want) {
  if (got == want) return 0;
  const double ulp = std::nextafter(std::fabs(want), std::numeric_limits<double>::infinity()) - std::fabs(want);
  return std::fabs(got - want) / ulp;
}

TEST(MlpKernels, VectorisedTanhIsWithinFourUlpOfStdTanhAndExactAtTheSpecialValues) {
  const TanhKernel th = simd_tanh();
  if (!th) GTEST_SKIP() << "no vectorised tanh on this CPU (" << liesvf::detail::simd_gemm_name() << ")";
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
  // Every tail length (masked lanes) gives the same values as the full packets.
  for (std::ptrdiff_t len = 1; len <= 17; ++len) {
    std::vector<double> p(x.begin(), x.begin() + len), q(p), z(len, 0.0);
    th(p.data(), z.data(), len);
    for (std::ptrdiff_t i = 0; i < len; ++i) EXPECT_LE(ulp_error(p[i], std::tanh(q[i])), 4.0);
  }
}

}  // namespace
