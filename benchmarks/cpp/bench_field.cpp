// VectorField evaluation (benchmarks/README.md). Per field file (benchmarks/make_fields.py):
//   Velocity/<field>        one pose, the public velocity (chart, K steps of F with J_F, LU solve, differential)
//   Latent/<field>          one pose, F only (no Jacobian): the share of the cost that J_F adds
//   FlowJacobian/<field>    one pose, F and J_F
//   VelocityAndJacobian/<field>  velocity() then flow_jacobian() (what a caller needing both pays today)
//   Batch/<field>/<batch>/<threads>   evaluate(poses, batch, out, threads), poses/s in items_per_second
// All publish per-call p50/p99 on the wall clock and the CPU clock (bench_common.hpp); the batches count the CPU
// time of all threads and use wall time for Google Benchmark's own rate (UseRealTime). Everything else runs on
// the calling thread.
#include <benchmark/benchmark.h>

#include <cstdio>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "bench_common.hpp"
#include "liesvf/field/vector_field.hpp"

namespace {
using liesvf::VectorField;
using namespace liesvf_bench;
constexpr int kPoses = 256;

struct Loaded {
  VectorField field;
  std::vector<Eigen::MatrixXd> poses;
};

// Each file is loaded once per process (Google Benchmark calls a benchmark function several times, and the
// paper model's load, dominated by the certificate's SVD, takes seconds).
const Loaded& load(const std::string& name) {
  static std::map<std::string, std::unique_ptr<Loaded>> cache;
  auto& slot = cache[name];
  if (!slot) {
    VectorField f = VectorField::load(field_path(name));
    slot = std::make_unique<Loaded>(Loaded{f, poses_in_domain(f, kPoses)});
  }
  return *slot;
}

void velocity(benchmark::State& st, const std::string& name) {
  const Loaded& L = load(name);
  VectorField::Workspace ws(L.field);
  std::size_t i = 0;
  timed_loop(st, 1, [&] {
    VectorField::Vector v = L.field.velocity(ws, L.poses[i]);
    benchmark::DoNotOptimize(v);
    i = (i + 1) % kPoses;
  });
}

void latent(benchmark::State& st, const std::string& name) {
  const Loaded& L = load(name);
  VectorField::Workspace ws(L.field);
  std::size_t i = 0;
  timed_loop(st, 1, [&] {
    VectorField::Vector v = L.field.latent(ws, L.poses[i]);
    benchmark::DoNotOptimize(v);
    i = (i + 1) % kPoses;
  });
}

void flow_jacobian(benchmark::State& st, const std::string& name) {
  const Loaded& L = load(name);
  VectorField::Workspace ws(L.field);
  std::size_t i = 0;
  timed_loop(st, 1, [&] {
    VectorField::Matrix J = L.field.flow_jacobian(ws, L.poses[i]);
    benchmark::DoNotOptimize(J);
    i = (i + 1) % kPoses;
  });
}

void velocity_and_jacobian(benchmark::State& st, const std::string& name) {
  const Loaded& L = load(name);
  VectorField::Workspace ws(L.field);
  std::size_t i = 0;
  timed_loop(st, 1, [&] {
    VectorField::Vector v = L.field.velocity(ws, L.poses[i]);
    VectorField::Matrix J = L.field.flow_jacobian(ws, L.poses[i]);
    benchmark::DoNotOptimize(v);
    benchmark::DoNotOptimize(J);
    i = (i + 1) % kPoses;
  });
}

void batch(benchmark::State& st, const std::string& name, int n, int threads) {
  const Loaded& L = load(name);
  std::vector<Eigen::MatrixXd> poses;
  for (int k = 0; k < n; ++k) poses.push_back(L.poses[k % kPoses]);
  const std::vector<double> packed = pack_row_major(poses);
  std::vector<double> out(static_cast<std::size_t>(n) * L.field.velocity_dim());
  timed_loop(
      st, 1,
      [&] {
        L.field.evaluate(packed.data(), n, out.data(), threads);
        benchmark::DoNotOptimize(out.data());
        benchmark::ClobberMemory();
      },
      CLOCK_PROCESS_CPUTIME_ID);  // all threads' CPU time
  st.SetItemsProcessed(st.iterations() * n);
  st.counters["batch"] = n;
  st.counters["threads"] = threads;
}

void register_all() {
  (void)VectorField::load(field_path("se3_default"));  // fail early (with a hint) if the files are missing
  const std::vector<std::string> single = {
      "se3_default", "se3_paper", "so2_default", "so3_default", "se2_default", "s2_default",
      "se3_w16_l2_k10", "se3_w32_l2_k10", "se3_w64_l2_k10", "se3_w128_l2_k10", "se3_w256_l2_k10",
      "se3_w512_l2_k10", "se3_w32_l1_k10", "se3_w32_l3_k10", "se3_w32_l4_k10", "se3_w32_l2_k1",
      "se3_w32_l2_k2", "se3_w32_l2_k5", "se3_w32_l2_k20", "se3_w32_l2_k40"};
  for (const std::string& n : single)
    benchmark::RegisterBenchmark(("Velocity/" + n).c_str(), velocity, n);  // single thread: rate on CPU time
  for (const std::string& n : {std::string("se3_default"), std::string("se3_paper")}) {
    benchmark::RegisterBenchmark(("Latent/" + n).c_str(), latent, n);
    benchmark::RegisterBenchmark(("FlowJacobian/" + n).c_str(), flow_jacobian, n);
    benchmark::RegisterBenchmark(("VelocityAndJacobian/" + n).c_str(), velocity_and_jacobian, n);
  }
  const std::vector<int> sizes_default = {1, 4, 16, 64, 256, 1024, 4096};
  const std::vector<int> sizes_paper = {1, 4, 16, 64, 256};
  for (int threads : {1, 2}) {
    for (int n : sizes_default)
      benchmark::RegisterBenchmark(("Batch/se3_default/" + std::to_string(n) + "/" + std::to_string(threads)).c_str(),
                                   batch, std::string("se3_default"), n, threads)->UseRealTime();
    for (int n : sizes_paper)
      benchmark::RegisterBenchmark(("Batch/se3_paper/" + std::to_string(n) + "/" + std::to_string(threads)).c_str(),
                                   batch, std::string("se3_paper"), n, threads)->UseRealTime();
  }
}
}  // namespace

int main(int argc, char** argv) {
  try {
    register_all();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_field: %s\n(run benchmarks/make_fields.py first, or set LIESVF_BENCH_FIELDS)\n", e.what());
    return 2;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  benchmark::RunSpecifiedBenchmarks();
  benchmark::Shutdown();
  return 0;
}
