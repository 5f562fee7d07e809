// RateLoop: absolute deadlines (no drift with per-cycle work), overrun detection and counting, statistics.
// The machine is shared, so the timing bounds are loose; the properties they check are structural (an
// accumulating-drift loop or a loop that never counts overruns fails them by a wide margin).
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>

#include "liesvf/control/rate_loop.hpp"
#include "liesvf/errors.hpp"

namespace {

void busy_for(double seconds) {
  const double end = liesvf::monotonic_seconds() + seconds;
  while (liesvf::monotonic_seconds() < end) {
  }
}

TEST(RateLoop, MonotonicClockAdvances) {
  const double a = liesvf::monotonic_seconds();
  std::this_thread::sleep_for(std::chrono::milliseconds(5));
  const double b = liesvf::monotonic_seconds();
  EXPECT_GE(b - a, 0.005);
  EXPECT_LT(b - a, 1.0);
}

TEST(RateLoop, WorkDoesNotDelayTheGrid) {
  // 200 cycles at 500 Hz with 1 ms of work each. With absolute deadlines the wall time is (200 + missed) periods
  // plus the last wake-up latency, whatever the load; a loop sleeping one period after its work would take
  // 200 ms longer.
  const double T = 0.002;
  liesvf::RateLoop loop(1.0 / T);
  loop.start();
  const double t0 = liesvf::monotonic_seconds();
  double last_latency = 0.0;
  for (int k = 0; k < 200; ++k) {
    busy_for(0.001);
    loop.wait();
    last_latency = liesvf::monotonic_seconds() - loop.deadline();
  }
  const double elapsed = liesvf::monotonic_seconds() - t0;
  const auto s = loop.stats();
  std::printf("[rate 500 Hz, 1 ms work] elapsed %.4f s, overruns %llu (missed %llu), period error mean %.1f us "
              "p99 %.1f us max %.1f us, wake latency mean %.1f us\n",
              elapsed, static_cast<unsigned long long>(s.overruns), static_cast<unsigned long long>(s.missed),
              s.mean_period_error * 1e6, s.p99_period_error * 1e6, s.max_period_error * 1e6,
              s.mean_wake_latency * 1e6);
  EXPECT_EQ(s.cycles, 200u);
  const double grid = (200.0 + static_cast<double>(s.missed)) * T;
  EXPECT_NEAR(loop.deadline() - t0, grid, 1e-3);  // still on the grid of the start
  EXPECT_GE(elapsed, grid - 1e-3);                 // never early
  EXPECT_LE(elapsed, grid + last_latency + 2e-3);  // no drift accumulated from the work
  EXPECT_LE(s.p99_period_error, s.max_period_error);
  EXPECT_LE(s.mean_period_error, s.max_period_error);
}

TEST(RateLoop, OverrunsAreCountedAndThePhaseKept) {
  liesvf::RateLoop loop(1000.0);
  loop.start();
  const double t0 = liesvf::monotonic_seconds();
  int late = 0;
  for (int k = 0; k < 100; ++k) {
    if (k == 30 || k == 60) busy_for(0.0055);  // 5.5 periods of work: the next deadline(s) pass
    late += !loop.wait();
  }
  const auto s = loop.stats();
  std::printf("[rate 1 kHz, 2 overruns] overruns %llu, missed %llu, max period error %.1f us\n",
              static_cast<unsigned long long>(s.overruns), static_cast<unsigned long long>(s.missed),
              s.max_period_error * 1e6);
  EXPECT_GE(s.overruns, 2u);
  EXPECT_EQ(static_cast<std::uint64_t>(late), s.overruns);
  EXPECT_GE(s.missed, 8u);  // 2 x 5 grid points skipped (the first one each time is the released one)
  EXPECT_GE(s.max_period_error, 0.004);
  // Phase kept: the deadline is still on the 1 ms grid from the start.
  const double cycles_on_grid = (loop.deadline() - t0) / 1e-3;
  EXPECT_NEAR(cycles_on_grid, std::round(cycles_on_grid), 0.05);
  EXPECT_NEAR(cycles_on_grid, 100 + static_cast<double>(s.missed), 0.5);
}

TEST(RateLoop, StatisticsOfAQuietLoop) {
  liesvf::RateLoop loop(2000.0, 64);  // window smaller than the run: the ring wraps
  for (int k = 0; k < 400; ++k) loop.wait();
  const auto s = loop.stats();
  EXPECT_EQ(s.cycles, 400u);
  EXPECT_GE(s.p99_period_error, 0.0);
  EXPECT_LE(s.p99_period_error, s.max_period_error);
  EXPECT_GE(s.mean_wake_latency, 0.0);
  EXPECT_LE(s.mean_wake_latency, s.max_wake_latency);
}

TEST(RateLoop, P99SeesTheSlowCycles) {
  // Every 10th cycle carries 3 ms of work at 1 kHz: >= 10 % of the periods are >= 2 ms off, so p99 is too
  // (load can only make cycles later).
  liesvf::RateLoop loop(1000.0);
  for (int k = 0; k < 200; ++k) {
    if (k % 10 == 5) busy_for(0.003);
    loop.wait();
  }
  const auto s = loop.stats();
  EXPECT_GE(s.p99_period_error, 2e-3);
  EXPECT_GE(s.overruns, 20u);
}

TEST(RateLoop, RejectsBadRates) {
  EXPECT_THROW(liesvf::RateLoop(0.0), liesvf::DomainError);
  EXPECT_THROW(liesvf::RateLoop(-5.0), liesvf::DomainError);
  EXPECT_THROW(liesvf::RateLoop(std::nan("")), liesvf::DomainError);
  EXPECT_THROW(liesvf::RateLoop(100.0, 0), liesvf::DomainError);
}

}  // namespace
