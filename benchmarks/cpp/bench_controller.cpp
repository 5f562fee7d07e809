// The full real-time step VelocityController::update for the 7-DoF KUKA LWR4 (urdf/kuka_lwr4.urdf, base "world",
// tip "R_endeffector_link"), and its parts: FK + Jacobian, the field's twist, update() with the analytic
// LogLinearField (the controller's own cost). Joint states cycle through 256 configurations near a
// non-singular posture; the target is 10 cm / 0.2 rad away from it, so the field pose stays inside its domain.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "liesvf/control/controller.hpp"
#include "liesvf/control/robot.hpp"
#include "liesvf/field/analytic_field.hpp"
#include "liesvf/field/task_adapters.hpp"
#include "liesvf/field/vector_field.hpp"

namespace {
using namespace liesvf;
using namespace liesvf_bench;
constexpr int kStates = 256;

Robot kuka() {
  return Robot::from_urdf_file(std::string(LIESVF_SOURCE_DIR) + "/urdf/kuka_lwr4.urdf", "world", "R_endeffector_link");
}

struct Setup {
  Robot robot = kuka();
  std::vector<Eigen::VectorXd> q;
  Eigen::Matrix4d target;
  Setup() {
    Eigen::VectorXd q0(robot.dof());
    q0 << 0.3, 0.6, -0.2, -1.2, 0.1, 0.8, 0.2;
    std::mt19937_64 rng(11);
    std::uniform_real_distribution<double> u(-0.05, 0.05);
    for (int i = 0; i < kStates; ++i) {
      Eigen::VectorXd qi = q0;
      for (int j = 0; j < qi.size(); ++j) qi(j) += u(rng);
      q.push_back(qi);
    }
    target = robot.fk(q0);
    target.block<3, 1>(0, 3) += Eigen::Vector3d(0.05, -0.05, 0.07);
    target.topLeftCorner<3, 3>() = target.topLeftCorner<3, 3>() * so3::exp(Eigen::Vector3d(0.1, 0.15, -0.1));
  }
};

void run_update(benchmark::State& st, std::shared_ptr<TaskSpaceField> field) {
  Setup s;
  VelocityController ctl(s.robot, std::move(field));
  ctl.set_target(s.target, 0.0);
  std::size_t i = 0;
  double now = 0.0;
  bool ok = true;
  timed_loop(st, 1, [&] {
    now += 0.002;
    ok = ctl.update(s.q[i], now) && ok;
    benchmark::DoNotOptimize(ctl.command().data());
    i = (i + 1) % kStates;
  });
  if (!ok) st.SkipWithError("update() returned false (a fault): the numbers would not be the nominal path");
}

// Loaded once per process (see bench_field.cpp).
const VectorField& field(const std::string& name) {
  static std::map<std::string, std::unique_ptr<VectorField>> cache;
  auto& slot = cache[name];
  if (!slot) slot = std::make_unique<VectorField>(VectorField::load(field_path(name)));
  return *slot;
}

void update_field(benchmark::State& st, const std::string& name) { run_update(st, make_task_field(field(name))); }

void update_analytic(benchmark::State& st) { run_update(st, std::make_shared<LogLinearField>(1.0, 1.0)); }

void fk_and_jacobian(benchmark::State& st) {
  Setup s;
  Kinematics kin(s.robot);
  Eigen::Matrix4d pose;
  Eigen::Matrix<double, 6, Eigen::Dynamic> J(6, s.robot.dof());
  std::size_t i = 0;
  timed_loop(st, 8, [&] {
    kin.fk_and_jacobian(s.q[i], pose, J);
    benchmark::DoNotOptimize(J.data());
    i = (i + 1) % kStates;
  });
}

void field_twist(benchmark::State& st, const std::string& name) {
  Setup s;
  const auto task = make_task_field(field(name));
  std::vector<Eigen::Matrix4d> poses;
  for (const auto& q : s.q) poses.push_back(s.robot.fk(q));
  Vector6d xi;
  std::size_t i = 0;
  bool ok = true;
  timed_loop(st, 1, [&] {
    ok = task->twist(poses[i], s.target, xi) && ok;
    benchmark::DoNotOptimize(xi);
    i = (i + 1) % kStates;
  });
  if (!ok) st.SkipWithError("twist() returned false");
}
}  // namespace

int main(int argc, char** argv) {
  try {
    (void)kuka();
    (void)VectorField::load(field_path("se3_default"));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_controller: %s\n(run benchmarks/make_fields.py first)\n", e.what());
    return 2;
  }
  benchmark::RegisterBenchmark("Kuka/FkAndJacobian", fk_and_jacobian);
  benchmark::RegisterBenchmark("Kuka/Update/analytic", update_analytic);
  for (const std::string n : {"se3_default", "se3_euler", "se3_paper"}) {
    benchmark::RegisterBenchmark(("Kuka/FieldTwist/" + n).c_str(), field_twist, n);
    benchmark::RegisterBenchmark(("Kuka/Update/" + n).c_str(), update_field, n);
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
