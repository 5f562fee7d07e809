#pragma once
// A fixed-rate loop on CLOCK_MONOTONIC with absolute deadlines (clock_nanosleep TIMER_ABSTIME), so the period does
// not drift with the work done in each cycle, plus overrun counting and period-jitter statistics.
//
// Deadlines lie on the grid t0 + k T. wait() sleeps until the next grid point. If that point has already passed
// (the cycle's work overran), wait() does not sleep, counts one overrun (and the grid points missed), and the
// next deadline is the next grid point in the future: the loop stays in phase instead of bursting to catch up.
// Period error of a cycle = |(wake time - previous wake time) - T|; mean and max are over all cycles, p99 over the
// last `window` cycles (a ring preallocated at construction: wait() allocates nothing).
#include <cstdint>
#include <string>
#include <vector>

namespace liesvf {

/// CLOCK_MONOTONIC in seconds.
double monotonic_seconds() noexcept;

/// Tries to make the calling thread real-time: SCHED_FIFO at `priority` and mlockall. Returns false (with the
/// reason in *why) when not permitted; the loop still runs, just without the guarantees.
bool make_thread_realtime(int priority, std::string* why = nullptr);

struct PeriodStats {
  std::uint64_t cycles = 0;        ///< completed wait() calls
  std::uint64_t overruns = 0;      ///< wait() calls that found their deadline passed
  std::uint64_t missed = 0;        ///< grid points skipped by those overruns
  double mean_period_error = 0.0;  ///< [s]
  double p99_period_error = 0.0;   ///< [s]
  double max_period_error = 0.0;   ///< [s]
  double mean_wake_latency = 0.0;  ///< wake time - deadline, [s] (cycles that slept)
  double max_wake_latency = 0.0;
};

class RateLoop {
 public:
  /// Throws DomainError unless rate_hz is finite and > 0 and window >= 1.
  explicit RateLoop(double rate_hz, std::size_t window = 1 << 16);

  /// Anchors the grid: t0 = now. Resets the statistics. Called by the first wait() if not called before.
  void start() noexcept;
  /// Sleeps until the next deadline. Returns false on an overrun (no sleep). Real-time safe.
  bool wait() noexcept;
  /// The current deadline (the grid time of the cycle that wait() just released), seconds, CLOCK_MONOTONIC.
  double deadline() const noexcept { return static_cast<double>(deadline_ns_) * 1e-9; }
  double period() const noexcept { return static_cast<double>(period_ns_) * 1e-9; }
  std::uint64_t overruns() const noexcept { return overruns_; }
  /// Not real-time (sorts a copy of the window).
  PeriodStats stats() const;

 private:
  std::int64_t period_ns_;
  std::int64_t t0_ns_ = 0, deadline_ns_ = 0, last_wake_ns_ = -1;
  bool started_ = false;
  std::uint64_t cycles_ = 0, overruns_ = 0, missed_ = 0, slept_ = 0, periods_ = 0;
  double sum_error_ = 0.0, max_error_ = 0.0, sum_latency_ = 0.0, max_latency_ = 0.0;
  std::vector<double> window_;  // ring of period errors
  std::size_t window_next_ = 0, window_count_ = 0;
};

}  // namespace liesvf
