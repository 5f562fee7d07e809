// The 1 kHz control loop end to end: RateLoop (absolute deadlines, CLOCK_MONOTONIC) with
// VelocityController::update inside, the learned default SE(3) field (build/bench/fields/se3_default) on the
// simulated KUKA LWR4 (liesvf::Sim), the target switching between two poses every 5 s so that the arm keeps
// moving. Reports overruns, the period error (p99 over the whole run, mean, max), the wake latency, the cost of
// update() per cycle (wall and thread CPU), and the load average while it ran (a sampler thread, every second).
// Not a Google Benchmark suite (its own main): a fixed-duration run.
//
//   bench_rate_loop [--seconds 60] [--rate 1000] [--field FILE] [--rt-priority P] [--json OUT]
//
// Nothing here allocates in the loop (the statistics are preallocated).
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "bench_common.hpp"
#include "liesvf/control/controller.hpp"
#include "liesvf/control/rate_loop.hpp"
#include "liesvf/control/robot.hpp"
#include "liesvf/control/sim.hpp"
#include "liesvf/field/task_adapters.hpp"
#include "liesvf/field/vector_field.hpp"
#include "liesvf/lie/lie.hpp"

namespace {
double thread_cpu() {
  timespec ts;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}
double load1() {
  std::ifstream f("/proc/loadavg");
  double l = -1;
  f >> l;
  return l;
}
double pct(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(q * (v.size() - 1) + 0.5))];
}
}  // namespace

int main(int argc, char** argv) {
  using namespace liesvf;
  double seconds = 60, rate = 1000;
  int rt_priority = 0;
  std::string field_file, json_out;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--seconds") seconds = std::atof(v.c_str());
    else if (a == "--rate") rate = std::atof(v.c_str());
    else if (a == "--field") field_file = v;
    else if (a == "--rt-priority") rt_priority = std::atoi(v.c_str());
    else if (a == "--json") json_out = v;
    else {
      std::fprintf(stderr, "bench_rate_loop: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  if (field_file.empty()) field_file = liesvf_bench::field_path("se3_default");

  const Robot robot =
      Robot::from_urdf_file(std::string(LIESVF_SOURCE_DIR) + "/urdf/kuka_lwr4.urdf", "world", "R_endeffector_link");
  const VectorField field = VectorField::load(field_file);
  Eigen::VectorXd q0(robot.dof());
  q0 << 0.3, 0.6, -0.2, -1.2, 0.1, 0.8, 0.2;
  Eigen::Matrix4d targets[2];
  targets[0] = robot.fk(q0);
  targets[0].block<3, 1>(0, 3) += Eigen::Vector3d(0.05, -0.05, 0.07);
  targets[0].topLeftCorner<3, 3>() = targets[0].topLeftCorner<3, 3>() * so3::exp(Eigen::Vector3d(0.1, 0.15, -0.1));
  targets[1] = robot.fk(q0);
  targets[1].block<3, 1>(0, 3) += Eigen::Vector3d(-0.06, 0.04, -0.05);
  targets[1].topLeftCorner<3, 3>() = targets[1].topLeftCorner<3, 3>() * so3::exp(Eigen::Vector3d(-0.1, 0.05, 0.15));

  VelocityController ctl(robot, std::make_shared<SE3FieldAdapter>(field));
  Sim sim(robot, q0);
  const double T = 1.0 / rate;
  const std::size_t n = static_cast<std::size_t>(std::llround(seconds * rate));
  std::vector<double> upd_wall(n), upd_cpu(n);
  std::vector<std::size_t> overrun_at;  // cycle indices of the overruns (reserved: no allocation in the loop)
  overrun_at.reserve(n);

  std::string rt_why;
  const bool rt = rt_priority > 0 && make_thread_realtime(rt_priority, &rt_why);

  std::atomic<bool> done{false};
  std::vector<double> loads;
  loads.reserve(static_cast<std::size_t>(seconds) + 10);
  loads.push_back(load1());
  std::thread sampler([&] {
    while (!done.load()) {
      for (int k = 0; k < 10 && !done.load(); ++k) std::this_thread::sleep_for(std::chrono::milliseconds(100));
      if (!done.load()) loads.push_back(load1());
    }
  });

  RateLoop loop(rate, n);
  loop.start();
  ctl.set_target(targets[0], loop.deadline());
  std::size_t faults = 0;
  const std::size_t switch_every = static_cast<std::size_t>(5 * rate);
  for (std::size_t k = 0; k < n; ++k) {
    if (!loop.wait()) overrun_at.push_back(k);
    const double now = loop.deadline();
    if (k > 0 && k % switch_every == 0) ctl.set_target(targets[(k / switch_every) % 2], now);
    const double w0 = monotonic_seconds(), c0 = thread_cpu();
    if (!ctl.update(sim.measured(), now)) ++faults;
    upd_wall[k] = monotonic_seconds() - w0;
    upd_cpu[k] = thread_cpu() - c0;
    sim.step(ctl.command(), T);
  }
  done = true;
  sampler.join();
  loads.push_back(load1());
  const PeriodStats s = loop.stats();
  const double lmin = *std::min_element(loads.begin(), loads.end()), lmax = *std::max_element(loads.begin(), loads.end());
  const double lmed = pct(loads, 0.5);

  std::printf("bench_rate_loop: %.0f s at %.0f Hz, field %s, SCHED_FIFO %s\n", seconds, rate, field_file.c_str(),
              rt ? "yes" : ("no (" + (rt_priority > 0 ? rt_why : std::string("not asked")) + ")").c_str());
  std::printf("  cycles %llu, overruns %llu (grid points missed %llu), controller faults %zu\n",
              static_cast<unsigned long long>(s.cycles), static_cast<unsigned long long>(s.overruns),
              static_cast<unsigned long long>(s.missed), faults);
  std::printf("  period error: p99 %.2f us, mean %.2f us, max %.1f us; wake latency mean %.2f us, max %.1f us\n",
              s.p99_period_error * 1e6, s.mean_period_error * 1e6, s.max_period_error * 1e6, s.mean_wake_latency * 1e6,
              s.max_wake_latency * 1e6);
  std::printf("  update(): wall p50 %.2f us, p99 %.2f us, max %.1f us; CPU p50 %.2f us, p99 %.2f us, max %.1f us\n",
              pct(upd_wall, 0.5) * 1e6, pct(upd_wall, 0.99) * 1e6, pct(upd_wall, 1.0) * 1e6, pct(upd_cpu, 0.5) * 1e6,
              pct(upd_cpu, 0.99) * 1e6, pct(upd_cpu, 1.0) * 1e6);
  std::printf("  load average (1 min) while running: median %.2f, range %.2f-%.2f (2 cores shared)\n", lmed, lmin, lmax);
  // When the overruns happened (start-up or throughout), and the largest gap between update()'s wall and CPU
  // time (the thread preempted in the middle of its work).
  double stolen = 0;
  for (std::size_t k = 0; k < n; ++k) stolen = std::max(stolen, upd_wall[k] - upd_cpu[k]);
  const std::size_t buckets = 6;
  std::vector<std::size_t> hist(buckets, 0);
  std::size_t first_second = 0;
  for (std::size_t k : overrun_at) {
    ++hist[std::min(buckets - 1, k * buckets / n)];
    if (k < static_cast<std::size_t>(rate)) ++first_second;
  }
  std::printf("  overruns in the first second %zu; per sixth of the run:", first_second);
  for (std::size_t b : hist) std::printf(" %zu", b);
  std::printf("\n  largest update() wall - CPU time (preempted inside update()): %.1f us\n", stolen * 1e6);
  const double err = (sim.robot().fk(sim.q()).block<3, 1>(0, 3) - ctl.target().block<3, 1>(0, 3)).norm();
  std::printf("  final position error %.3g m\n", err);
  if (!json_out.empty()) {
    std::ofstream f(json_out);
    f << "{\"seconds\": " << seconds << ", \"rate_hz\": " << rate << ", \"sched_fifo\": " << (rt ? "true" : "false")
      << ", \"cycles\": " << s.cycles << ", \"overruns\": " << s.overruns << ", \"missed\": " << s.missed
      << ", \"faults\": " << faults << ", \"p99_period_error_s\": " << s.p99_period_error
      << ", \"mean_period_error_s\": " << s.mean_period_error << ", \"max_period_error_s\": " << s.max_period_error
      << ", \"mean_wake_latency_s\": " << s.mean_wake_latency << ", \"max_wake_latency_s\": " << s.max_wake_latency
      << ", \"update_wall_p50_s\": " << pct(upd_wall, 0.5) << ", \"update_wall_p99_s\": " << pct(upd_wall, 0.99)
      << ", \"update_wall_max_s\": " << pct(upd_wall, 1.0) << ", \"update_cpu_p50_s\": " << pct(upd_cpu, 0.5)
      << ", \"update_cpu_p99_s\": " << pct(upd_cpu, 0.99) << ", \"load1_median\": " << lmed
      << ", \"overruns_first_second\": " << first_second << ", \"overruns_per_sixth\": [" << hist[0] << ", "
      << hist[1] << ", " << hist[2] << ", " << hist[3] << ", " << hist[4] << ", " << hist[5] << "]"
      << ", \"update_max_wall_minus_cpu_s\": " << stolen << ", \"load1_min\": " << lmin << ", \"load1_max\": " << lmax << ", \"final_position_error_m\": " << err << "}\n";
  }
  return 0;
}
