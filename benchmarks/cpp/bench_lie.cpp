// Lie maps per group (Exp, Log, left Jacobian and its inverse, adjoint): mean time per call over a rotating set
// of 256 random arguments (angles up to 3, so both the closed forms and, rarely, the series branches run).
// SO(2) timings are of the 1 x 1 struct maps (lie::SO2), a little above the scalar so2:: functions.
#include <benchmark/benchmark.h>

#include <random>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "liesvf/lie/lie.hpp"

namespace {
using namespace liesvf;
constexpr int kN = 256;

template <int D>
std::vector<Eigen::Matrix<double, D, 1>> tangents(double scale) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(-scale, scale);
  std::vector<Eigen::Matrix<double, D, 1>> v(kN);
  for (auto& x : v)
    for (int i = 0; i < D; ++i) x(i) = u(rng);
  return v;
}

// Runs f(arg_i) over the set, i cycling.
template <class Args, class Fn>
void cycle(benchmark::State& st, const Args& args, Fn fn) {
  std::size_t i = 0;
  for (auto _ : st) {
    auto r = fn(args[i]);
    benchmark::DoNotOptimize(r);
    i = (i + 1) & (kN - 1);
  }
  st.SetItemsProcessed(st.iterations());
}

// One set of benchmarks per group, from the group structs (liesvf/lie/group_base.hpp): BM_<group>_<map>.
template <class G>
std::vector<typename G::template Tangent<double>> group_tangents() {
  // Angles up to ~3 for SO(2), 1.7 rad per axis for SO(3); unit scale for the rigid groups.
  return tangents<G::kDof>(G::kRigid ? 1.0 : G::kRotDof == 1 ? 3.0 : 1.7);
}
template <class G>
std::vector<typename G::template Pose<double>> group_poses() {
  std::vector<typename G::template Pose<double>> X;
  for (const auto& x : group_tangents<G>()) X.push_back(G::exp(x));
  return X;
}
template <class G>
void register_group() {
  using T = typename G::template Tangent<double>;
  using P = typename G::template Pose<double>;
  const std::string name = std::string("BM_") + G::kName + "_";
  benchmark::RegisterBenchmark((name + "Exp").c_str(), [](benchmark::State& st) {
    cycle(st, group_tangents<G>(), [](const T& x) { return G::exp(x); });
  });
  benchmark::RegisterBenchmark((name + "Log").c_str(), [](benchmark::State& st) {
    cycle(st, group_poses<G>(), [](const P& X) { return G::log(X); });
  });
  benchmark::RegisterBenchmark((name + "LeftJacobian").c_str(), [](benchmark::State& st) {
    cycle(st, group_tangents<G>(), [](const T& x) { return G::left_jacobian(x); });
  });
  benchmark::RegisterBenchmark((name + "LeftJacobianInv").c_str(), [](benchmark::State& st) {
    cycle(st, group_tangents<G>(), [](const T& x) { return G::left_jacobian_inv(x); });
  });
  benchmark::RegisterBenchmark((name + "Adjoint").c_str(), [](benchmark::State& st) {
    cycle(st, group_poses<G>(), [](const P& X) { return G::adjoint(X); });
  });
}

// --- S2
void BM_S2_ExpAt(benchmark::State& st) {
  const Eigen::Vector3d b = Eigen::Vector3d(0.3, -0.2, 0.9).normalized();
  cycle(st, tangents<2>(1.5), [&](const Eigen::Vector2d& v) { return s2::exp(v, b); });
}
void BM_S2_LogAt(benchmark::State& st) {
  const Eigen::Vector3d b = Eigen::Vector3d(0.3, -0.2, 0.9).normalized();
  std::vector<Eigen::Vector3d> X;
  for (const auto& v : tangents<2>(1.5)) X.push_back(s2::exp(v, b));
  cycle(st, X, [&](const Eigen::Vector3d& x) { return s2::log(x, b); });
}

BENCHMARK(BM_S2_ExpAt);
BENCHMARK(BM_S2_LogAt);
}  // namespace

int main(int argc, char** argv) {
  register_group<lie::SO2>();
  register_group<lie::SO3>();
  register_group<lie::SE2>();
  register_group<lie::SE3>();
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
