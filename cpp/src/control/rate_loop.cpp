#include "liesvf/control/rate_loop.hpp"

#include <sched.h>
#include <sys/mman.h>
#include <time.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>

#include "liesvf/errors.hpp"

namespace liesvf {
namespace {

std::int64_t now_ns() noexcept {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

void sleep_until_ns(std::int64_t t) noexcept {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t / 1000000000LL);
  ts.tv_nsec = static_cast<long>(t % 1000000000LL);
  // Absolute deadline: an interruption (EINTR) just sleeps again toward the same instant.
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace

double monotonic_seconds() noexcept { return static_cast<double>(now_ns()) * 1e-9; }

bool make_thread_realtime(int priority, std::string* why) {
  sched_param sp{};
  sp.sched_priority = priority;
  if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) {
    if (why) *why = std::string("sched_setscheduler(SCHED_FIFO): ") + std::strerror(errno);
    return false;
  }
  if (mlockall(MCL_CURRENT | MCL_FUTURE) != 0) {
    if (why) *why = std::string("mlockall: ") + std::strerror(errno);
    return false;
  }
  return true;
}

RateLoop::RateLoop(double rate_hz, std::size_t window) {
  if (!(std::isfinite(rate_hz) && rate_hz > 0.0 && rate_hz <= 1e6))
    throw DomainError("RateLoop: rate must be in (0, 1e6] Hz");
  if (window < 1) throw DomainError("RateLoop: window must be >= 1");
  period_ns_ = std::max<std::int64_t>(1, static_cast<std::int64_t>(std::llround(1e9 / rate_hz)));
  window_.assign(window, 0.0);
}

void RateLoop::start() noexcept {
  t0_ns_ = now_ns();
  deadline_ns_ = t0_ns_;
  last_wake_ns_ = -1;
  started_ = true;
  cycles_ = overruns_ = missed_ = slept_ = periods_ = 0;
  sum_error_ = max_error_ = sum_latency_ = max_latency_ = 0.0;
  window_next_ = window_count_ = 0;
}

bool RateLoop::wait() noexcept {
  if (!started_) start();
  deadline_ns_ += period_ns_;
  std::int64_t now = now_ns();
  bool on_time = true;
  if (now >= deadline_ns_) {
    // Overrun: skip to the last grid point not after now (it is released immediately), stay in phase.
    on_time = false;
    ++overruns_;
    const std::int64_t skipped = (now - deadline_ns_) / period_ns_;
    missed_ += static_cast<std::uint64_t>(skipped);
    deadline_ns_ += skipped * period_ns_;
  } else {
    sleep_until_ns(deadline_ns_);
    now = now_ns();
    const double latency = static_cast<double>(now - deadline_ns_) * 1e-9;
    sum_latency_ += latency;
    max_latency_ = std::max(max_latency_, latency);
    ++slept_;
  }
  if (last_wake_ns_ >= 0) {
    const double err = std::abs(static_cast<double>(now - last_wake_ns_ - period_ns_)) * 1e-9;
    sum_error_ += err;
    max_error_ = std::max(max_error_, err);
    ++periods_;
    window_[window_next_] = err;
    window_next_ = (window_next_ + 1) % window_.size();
    window_count_ = std::min(window_count_ + 1, window_.size());
  }
  last_wake_ns_ = now;
  ++cycles_;
  return on_time;
}

PeriodStats RateLoop::stats() const {
  PeriodStats s;
  s.cycles = cycles_;
  s.overruns = overruns_;
  s.missed = missed_;
  if (periods_ > 0) {
    s.mean_period_error = sum_error_ / static_cast<double>(periods_);
    s.max_period_error = max_error_;
    std::vector<double> w(window_.begin(), window_.begin() + static_cast<std::ptrdiff_t>(window_count_));
    const std::size_t k = std::min(w.size() - 1, static_cast<std::size_t>(std::ceil(0.99 * w.size())) - 1);
    std::nth_element(w.begin(), w.begin() + static_cast<std::ptrdiff_t>(k), w.end());
    s.p99_period_error = w[k];
  }
  if (slept_ > 0) {
    s.mean_wake_latency = sum_latency_ / static_cast<double>(slept_);
    s.max_wake_latency = max_latency_;
  }
  return s;
}

}  // namespace liesvf
