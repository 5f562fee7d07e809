// VectorField::evaluate: the velocities of a batch of poses on a few std::threads, one Workspace each
// (cpp/include/liesvf/field/vector_field.hpp, "batch").
#include <algorithm>
#include <exception>
#include <functional>
#include <string>
#include <thread>
#include <vector>

#include "chart.hpp"
#include "field_kernels.hpp"
#include "liesvf/errors.hpp"

namespace liesvf {

using detail::Check;
using detail::Fault;
using detail::FieldKernels;
using detail::FieldModel;
using detail::Frame;
using detail::checked_frame;
using detail::check_pose;
using detail::throw_if_bad;

namespace {
void evaluate_impl(const VectorField& field, const FieldModel& m, const Frame& frame, const double* poses,
                   std::size_t batch, double* out, int threads) {
  if (batch == 0) return;
  if (!poses || !out) throw ShapeError("evaluate: null buffer");
  const std::size_t per = static_cast<std::size_t>(m.rows) * m.cols;
  std::size_t n = threads > 0 ? static_cast<std::size_t>(threads) : std::max(1u, std::thread::hardware_concurrency());
  n = std::min(n, std::max<std::size_t>(1, batch / 32));  // a thread costs ~ tens of evaluations to start

  auto work = [&](std::size_t begin, std::size_t end, std::exception_ptr& err) {
    try {
      VectorField::Workspace ws(field);
      Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, 4, 4> x(m.rows, m.cols);
      Vector v;
      for (std::size_t i = begin; i < end; ++i) {
        const double* p = poses + i * per;
        for (int r = 0; r < m.rows; ++r)
          for (int c = 0; c < m.cols; ++c) x(r, c) = p[r * m.cols + c];
        const Check chk = check_pose(m, x);
        if (chk.fault != Fault::None) throw_if_bad(m, chk, "evaluate: pose " + std::to_string(i));
        FieldKernels::velocity(m, ws, x, frame, v);
        if (!v.allFinite())
          throw DomainError("evaluate: pose " + std::to_string(i) + ": the velocity is not finite (pose too far away?)");
        for (int j = 0; j < m.m; ++j) out[i * m.m + j] = v(j);
      }
    } catch (...) {
      err = std::current_exception();
    }
  };

  std::vector<std::exception_ptr> errors(n);
  const std::size_t chunk = (batch + n - 1) / n;
  if (n == 1) {
    work(0, batch, errors[0]);
  } else {
    std::vector<std::thread> pool;
    pool.reserve(n);
    for (std::size_t t = 0; t < n; ++t) {
      const std::size_t begin = t * chunk, end = std::min(batch, begin + chunk);
      if (begin >= end) break;
      pool.emplace_back(work, begin, end, std::ref(errors[t]));
    }
    for (std::thread& th : pool) th.join();
  }
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);  // the first chunk's: the lowest bad index
}
}  // namespace

void VectorField::evaluate(const double* poses, std::size_t batch, double* out, int threads) const {
  evaluate_impl(*this, *m_, m_->frame, poses, batch, out, threads);
}

void VectorField::evaluate(const double* poses, std::size_t batch, double* out, const PoseRef& target,
                           int threads) const {
  evaluate_impl(*this, *m_, checked_frame(*m_, target), poses, batch, out, threads);
}
}  // namespace liesvf
