#pragma once
// Shared helpers of the liesvf benchmarks (benchmarks/README.md): where the weight files are, reproducible poses
// inside a field's domain, and per-call latency percentiles.
//
// Percentiles: Google Benchmark reports the mean time of an iteration. A controller cares about the tail, so the
// latency benchmarks time every sample (a block of `block` calls) on two clocks, wall and CPU, and publish
// per-call percentiles as counters (of the last run of the benchmark: with --benchmark_repetitions=N, one value
// per repetition; benchmarks/report/ (stats.py) takes medians over the repetitions).
#include <benchmark/benchmark.h>

#include <Eigen/Core>
#include <algorithm>
#include <chrono>
#include <ctime>
#include <cstdlib>
#include <fcntl.h>
#include <unistd.h>
#include <random>
#include <string>
#include <vector>

#include "liesvf/field/vector_field.hpp"
#include "liesvf/lie/lie.hpp"

namespace liesvf_bench {

/// Directory of the weight files: $LIESVF_BENCH_FIELDS, else <source>/build/bench/fields (make_fields.py).
inline std::string fields_dir() {
  if (const char* e = std::getenv("LIESVF_BENCH_FIELDS")) return e;
  return std::string(LIESVF_SOURCE_DIR) + "/build/bench/fields";
}

inline std::string field_path(const std::string& name) { return fields_dir() + "/" + name + ".safetensors"; }

/// A random rotation of angle <= max_angle (uniform axis).
inline Eigen::Matrix3d random_rotation(std::mt19937_64& rng, double max_angle) {
  std::normal_distribution<double> n(0.0, 1.0);
  std::uniform_real_distribution<double> a(0.0, max_angle);
  Eigen::Vector3d axis(n(rng), n(rng), n(rng));
  axis.normalize();
  return liesvf::so3::exp(Eigen::Vector3d(a(rng) * axis));
}

/// `count` poses of field's group, drawn inside the domain around the field's target (chart coordinates within
/// half the box and half the angle range), so that every Euler step runs the MLP. Each pose is a column-major
/// matrix of the group's shape.
inline std::vector<Eigen::MatrixXd> poses_in_domain(const liesvf::VectorField& f, int count, unsigned seed = 7) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-0.5, 0.5);
  const Eigen::VectorXd D = f.chart_scale();
  std::vector<Eigen::MatrixXd> out;
  out.reserve(count);
  const Eigen::MatrixXd& T = f.target();
  for (int i = 0; i < count; ++i) {
    Eigen::MatrixXd x = T;
    switch (f.group()) {
      case liesvf::Group::SO2: x = T * liesvf::so2::exp(u(rng) * D(0)); break;
      case liesvf::Group::SO3: x = T * random_rotation(rng, 0.5 * D(0)); break;
      case liesvf::Group::SE2: {
        Eigen::Matrix3d H = liesvf::se2::exp(Eigen::Vector3d(0, 0, u(rng) * D(2)));
        H(0, 2) = u(rng) * D(0);
        H(1, 2) = u(rng) * D(1);
        x = T * H;
        break;
      }
      case liesvf::Group::SE3: {
        Eigen::Matrix4d H = Eigen::Matrix4d::Identity();
        H.topLeftCorner<3, 3>() = random_rotation(rng, 0.5 * D(3));
        for (int k = 0; k < 3; ++k) H(k, 3) = u(rng) * D(k);
        x = T * H;
        break;
      }
      case liesvf::Group::S2: {
        const Eigen::Vector2d v(u(rng), u(rng));
        x = liesvf::s2::exp(Eigen::Vector2d(v * 0.5 * liesvf::lie::pi<double>()), Eigen::Vector3d(T.col(0)));
        break;
      }
    }
    out.push_back(x);
  }
  return out;
}

/// The same poses packed for VectorField::evaluate (each pose row-major, numpy C order).
inline std::vector<double> pack_row_major(const std::vector<Eigen::MatrixXd>& poses) {
  std::vector<double> out;
  for (const Eigen::MatrixXd& x : poses)
    for (int r = 0; r < x.rows(); ++r)
      for (int c = 0; c < x.cols(); ++c) out.push_back(x(r, c));
  return out;
}

inline double cpu_ns(clockid_t id) {
  timespec t;
  clock_gettime(id, &t);
  return 1e9 * static_cast<double>(t.tv_sec) + static_cast<double>(t.tv_nsec);
}

/// Profiling only the timed loops: run.sh starts `perf record --control=fifo:F -D -1` (events off) and sets
/// LIESVF_BENCH_PERF_CTL=F; the first timed loop switches the events on, so that loading a field (the paper
/// model's load-time SVD takes seconds) stays out of the profile.
inline void perf_enable_once() {
  static bool done = false;
  if (done) return;
  done = true;
  const char* path = std::getenv("LIESVF_BENCH_PERF_CTL");
  if (!path) return;
  const int fd = open(path, O_WRONLY);
  if (fd < 0) return;
  const char msg[] = "enable\n";
  if (write(fd, msg, sizeof msg - 1) < 0) { /* profiling is best effort */ }
  close(fd);
}

/// Runs fn() `block` times per sample and times each sample twice: wall clock, and the CPU time of this thread
/// (cpu_clock = CLOCK_THREAD_CPUTIME_ID) or of the whole process (CLOCK_PROCESS_CPUTIME_ID, for calls that
/// start threads). Publishes per-call percentiles: p50_ns / p99_ns / max_ns (wall) and cpu_p50_ns / cpu_p99_ns.
/// On a loaded machine the wall tail is dominated by preemption; the CPU time is what the call itself used.
/// (The CPU clock is a system call, ~0.1-1 us: only use it where a sample takes >= ~5 us, or raise block.)
template <class Fn>
void timed_loop(benchmark::State& state, int block, Fn&& fn, clockid_t cpu_clock = CLOCK_THREAD_CPUTIME_ID) {
  using clock = std::chrono::steady_clock;
  std::vector<double> wall, cpu;
  wall.reserve(1 << 16);
  cpu.reserve(1 << 16);
  perf_enable_once();
  for (auto _ : state) {
    const double c0 = cpu_ns(cpu_clock);
    const auto t0 = clock::now();
    for (int j = 0; j < block; ++j) fn();
    const auto t1 = clock::now();
    const double c1 = cpu_ns(cpu_clock);
    if (wall.size() < wall.capacity()) {
      wall.push_back(std::chrono::duration<double, std::nano>(t1 - t0).count() / block);
      cpu.push_back((c1 - c0) / block);
    }
  }
  state.SetItemsProcessed(state.iterations() * block);
  if (wall.empty()) return;
  std::sort(wall.begin(), wall.end());
  std::sort(cpu.begin(), cpu.end());
  auto pct = [](const std::vector<double>& v, double p) {
    return v[std::min(v.size() - 1, static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5))];
  };
  state.counters["p50_ns"] = pct(wall, 0.50);
  state.counters["p99_ns"] = pct(wall, 0.99);
  state.counters["max_ns"] = wall.back();
  state.counters["cpu_p50_ns"] = pct(cpu, 0.50);
  state.counters["cpu_p99_ns"] = pct(cpu, 0.99);
  state.counters["samples"] = static_cast<double>(wall.size());
  state.counters["block"] = block;
}

}  // namespace liesvf_bench
