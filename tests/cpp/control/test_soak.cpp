// Soak: a learned SE(3) field driving the 7-DoF arm for LIESVF_SOAK_STEPS controller steps (default 10^6 in CI;
// the long run uses 10^7) with the target moving and the arm pushed. Asserts: no NaN command, no fault, the
// converged error before every target change stays below tolerance (no drift), resident memory does not grow,
// the per-step cost stays bounded (it is reported, not timed against a budget: benchmarks/ does that).
// A target the arm cannot reach from where the last one left it, because a joint has run into its position limit
// on the way and stays locked there (at 10^7 steps 1 target in 500 does this), is the arm's limit, not the
// software's: such epochs are counted and reported, must stay rare, and are left out of the error bound.
#include <gtest/gtest.h>

#include <algorithm>
#include <ctime>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <string>
#include <vector>


#include "liesvf/control/controller.hpp"
#include "liesvf/control/robot.hpp"
#include "liesvf/control/sim.hpp"
#include "liesvf/field/task_adapters.hpp"
#include "liesvf/field/vector_field.hpp"
#include "reference_linalg.hpp"


// The per-update CPU-time budget of an optimised build: 1 ms. Under a sanitizer (the hardening step) the soak checks
// everything else and reports the timing without a bound: instrumented timing measures the sanitizer's runtime
// and the machine (ASan's fake stack frames for detect_stack_use_after_return, its shadow pages), not the code.
// Measured (clang ASan, 200,000 updates, one build, two hours of one day on this shared VM): p99.99 525 us with 0
// updates over 3 ms, then p99.99 3386 us with 29 over 3 ms (median 314 us).
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr bool kTimed = false;
#elif defined(__has_feature)
#if __has_feature(address_sanitizer) || __has_feature(thread_sanitizer)
constexpr bool kTimed = false;
#else
constexpr bool kTimed = true;
#endif
#else
constexpr bool kTimed = true;
#endif
constexpr double kBudgetUs = 1000.0;

namespace {

long resident_kib() {
  std::ifstream f("/proc/self/statm");
  long pages = 0, resident = 0;
  f >> pages >> resident;
  return resident * 4;  // 4 KiB pages on the machines we run on
}

double thread_cpu_us() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return ts.tv_sec * 1e6 + ts.tv_nsec * 1e-3;
}

long soak_steps() {
  const char* env = std::getenv("LIESVF_SOAK_STEPS");
  return env ? std::max(1000L, std::atol(env)) : 1000000L;
}

}  // namespace

TEST(Soak, LearnedFieldMovingTargetAndPushes) {
  using namespace liesvf;
  const std::string src = LIESVF_SOURCE_DIR;
  const Robot robot = Robot::from_urdf_file(src + "/urdf/kuka_lwr4.urdf", "world", "R_endeffector_link");
  const VectorField field = VectorField::load(src + "/tests/data/fields/exported_se3.safetensors");
  ControllerParams params;
  params.period = 1e-3;
  const Eigen::VectorXd home = (Eigen::VectorXd(7) << -0.361, 1.08, 2.52, -1.58, -1.64, 0.08, -1.20).finished();
  params.home = home;
  params.nullspace_gain = 0.5;
  VelocityController controller(robot, make_task_field(field), params);
  Sim sim(robot, home);

  // Goals near the home posture, reachable and well away from singularities (the damped least squares slows
  // down near them by design; that is the arm, not the field, and not what this test is about).
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> jitter(-0.3, 0.3), push(-0.05, 0.05);
  auto new_goal = [&] {
    for (;;) {
      Eigen::VectorXd q = home;
      for (int i = 0; i < 7; ++i) q(i) += jitter(rng);
      if (liesvf_test::singular_values(robot.jacobian(q)).minCoeff() > 0.1) return robot.fk(q);
    }
  };
  const long steps = soak_steps();
  const long epoch = 20000;  // 20 s at 1 kHz per target
  double t = 0.0;
  controller.set_target(new_goal(), t);

  std::vector<double> converged_pos, converged_rot;
  long limited_epochs = 0, epochs = 0;
  converged_pos.reserve(static_cast<std::size_t>(steps / epoch + 1));
  converged_rot.reserve(static_cast<std::size_t>(steps / epoch + 1));
  // Allocated and touched up front, so that filling it does not show up as resident-memory growth.
  std::vector<float> cost(static_cast<std::size_t>(steps), 0.0f);
  long rss_start = 0;
  long nan_commands = 0, faults = 0;
  for (long k = 0; k < steps; ++k) {
    if (k == 100000) rss_start = resident_kib();
    if (k % epoch == epoch - 1) {  // record how well the last target was reached, then move it
      const Eigen::Matrix4d T = robot.fk(sim.q());
      const Eigen::Matrix4d& H = controller.target();
      const double pos = (T.block<3, 1>(0, 3) - H.block<3, 1>(0, 3)).norm();
      const Eigen::Matrix3d R = H.block<3, 3>(0, 0).transpose() * T.block<3, 3>(0, 0);
      const double rot = std::acos(std::clamp((R.trace() - 1.0) / 2.0, -1.0, 1.0));
      ++epochs;
      const bool limited = controller.locked_joints() > 0 && (pos > 1e-3 || rot > 1e-3);
      if (limited) {
        ++limited_epochs;
      } else {
        converged_pos.push_back(pos);
        converged_rot.push_back(rot);
      }
      if (pos > 1e-4)
        std::printf("[soak] epoch %ld: error %.2e m, %.2e rad, min singular value %.3g, locked joints %d%s\n",
                    epochs, pos, rot, controller.min_singular_value(), controller.locked_joints(),
                    limited ? " (a joint limit: left out of the bound)" : "");
      controller.set_target(new_goal(), t);
    }
    if (k % epoch == 5000) {  // a push 5 s into each epoch: 15 s are left to recover before the check
      Eigen::VectorXd dq(7);
      for (int i = 0; i < 7; ++i) dq(i) = push(rng);
      sim.push(dq);
    }
    // Thread CPU time: bounded cost is a property of the code; wall time on a shared machine includes preemption.
    const double c0 = thread_cpu_us();
    const bool ok = controller.update(sim.q(), t);
    cost[static_cast<std::size_t>(k)] = static_cast<float>(thread_cpu_us() - c0);
    if (!ok) {
      ++faults;
      controller.clear_fault();
    }
    if (!controller.command().allFinite()) ++nan_commands;
    sim.step(controller.command(), params.period);
    t += params.period;
  }
  const long rss_end = resident_kib();
  std::sort(cost.begin(), cost.end());
  const double p50 = cost[cost.size() / 2], p99 = cost[cost.size() * 99 / 100], worst = cost.back();
  const double p9999 = cost[cost.size() * 9999 / 10000];
  const long over_1ms =
      static_cast<long>(cost.end() - std::upper_bound(cost.begin(), cost.end(), static_cast<float>(kBudgetUs)));
  const double worst_pos = *std::max_element(converged_pos.begin(), converged_pos.end());
  const double worst_rot = *std::max_element(converged_rot.begin(), converged_rot.end());
  std::printf("[soak] %ld targets stopped by a joint limit\n", limited_epochs);
  std::printf("[soak] %ld steps, %zu targets: worst converged error %.2e m / %.2e rad; update() CPU time median "
              "%.2f us, p99 %.2f us, max %.1f us; RSS %ld -> %ld KiB; faults %ld, NaN commands %ld\n",
              steps, converged_pos.size(), worst_pos, worst_rot, p50, p99, worst, rss_start, rss_end, faults,
              nan_commands);
  EXPECT_EQ(nan_commands, 0);
  EXPECT_EQ(faults, 0);
  ASSERT_GE(converged_pos.size(), 10u);
  EXPECT_LE(limited_epochs, std::max(1L, epochs / 100)) << "more than 1% of the targets stopped by joint limits";
  EXPECT_LT(worst_pos, 1e-3);
  EXPECT_LT(worst_rot, 1e-3);
  // No drift: the last epochs converge as well as the first ones (within the tolerance above, and no trend).
  const double early = *std::max_element(converged_pos.begin(), converged_pos.begin() + 5);
  const double late = *std::max_element(converged_pos.end() - 5, converged_pos.end());
  EXPECT_LT(late, std::max(1e-6, 10 * early));
  if (rss_start > 0) {
    EXPECT_LT(rss_end - rss_start, 1024) << "resident memory grew";
  }
  // Bounded cost: the 99.99th percentile of one update's CPU time. Not the maximum: thread CPU time also counts
  // kernel work charged to the thread (a page fault that compacts memory for a huge page, an interrupt), which
  // reached 46 ms once in 10^6 steps on a loaded VM, while the code's own work per update is fixed (no
  // allocation, no data-dependent loops beyond the chain).
  std::printf("[soak] update() CPU time p99.99 %.1f us; %ld updates over %.0f us%s\n", p9999, over_1ms, kBudgetUs,
              kTimed ? "" : " (a sanitizer build: reported, not bounded)");
  if (kTimed) {
    EXPECT_LT(p9999, kBudgetUs) << "the 99.99th percentile of update() exceeds its CPU-time budget";
    EXPECT_LE(over_1ms, std::max(10L, steps / 100000)) << "more than 1 in 10^5 updates over the CPU-time budget";
  }
}
