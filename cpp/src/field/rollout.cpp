// VectorField::rollout: a batch of starts integrated on the group by explicit steps of its exact motion, each
// start on its own so that it can stop when it arrives (cpp/include/liesvf/field/rollout.hpp). The result is
// allocated before the threads start; a step allocates nothing (fixed-capacity Eigen objects and one Workspace
// per thread).
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <exception>
#include <functional>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include "chart.hpp"
#include "field_kernels.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/modulated_field.hpp"
#include "liesvf/lie/lie.hpp"
#include "rollout_batch.hpp"

namespace liesvf {

using detail::Fault;
using detail::FieldKernels;
using detail::FieldModel;
using detail::Frame;

namespace {

using Pose = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, 4, 4>;

Eigen::Matrix2d so2_exp(double theta) {
  const double c = std::cos(theta), s = std::sin(theta);
  Eigen::Matrix2d R;
  R << c, -s, s, c;
  return R;
}

// x <- the pose reached along the constant public velocity v after h (rollout.hpp's table).
void move(const FieldModel& m, const Vector& v, double h, Pose& x) noexcept {
  switch (m.group) {
    case Group::SO2:
      x = (so2_exp(v(0) * h) * x.topLeftCorner<2, 2>()).eval();
      return;
    case Group::SO3:
      x = (lie::SO3::exp(Eigen::Vector3d(v.head<3>() * h)) * x.topLeftCorner<3, 3>()).eval();
      return;
    case Group::SE2:
      x.topLeftCorner<2, 2>() = (so2_exp(v(2) * h) * x.topLeftCorner<2, 2>()).eval();
      x.block<2, 1>(0, 2) += h * v.head<2>();
      return;
    case Group::SE3:
      x.topLeftCorner<3, 3>() = (lie::SO3::exp(Eigen::Vector3d(v.segment<3>(3) * h)) * x.topLeftCorner<3, 3>()).eval();
      x.block<3, 1>(0, 3) += h * v.head<3>();
      return;
    case Group::S2: {
      const Eigen::Vector3d p = x.col(0).head<3>();
      Eigen::Vector3d w = h * v.head<3>();
      w -= w.dot(p) * p;
      const double n = w.norm();
      const double sinc = n > 1e-12 ? std::sin(n) / n : 1.0;
      const Eigen::Vector3d y = std::cos(n) * p + sinc * w;
      x.col(0) = y / y.norm();
      return;
    }
  }
}

// The angle of a 2x2 / 3x3 rotation (atan2 forms: accurate near 0 and near pi).
double angle2(const Eigen::Matrix2d& R) { return std::abs(std::atan2(R(1, 0), R(0, 0))); }
double angle3(const Eigen::Matrix3d& R) {
  const Eigen::Vector3d a(R(2, 1) - R(1, 2), R(0, 2) - R(2, 0), R(1, 0) - R(0, 1));
  return std::atan2(0.5 * a.norm(), 0.5 * (R.trace() - 1.0));
}

// Within tol of the target: position (m) and rotation (rad) both (S2: the geodesic angle).
bool arrived(const FieldModel& m, const Eigen::MatrixXd& target, const Pose& x, double tol) noexcept {
  switch (m.group) {
    case Group::SO2:
      return angle2(target.topLeftCorner<2, 2>().transpose() * x.topLeftCorner<2, 2>()) < tol;
    case Group::SO3:
      return angle3(target.topLeftCorner<3, 3>().transpose() * x.topLeftCorner<3, 3>()) < tol;
    case Group::SE2:
      return (x.block<2, 1>(0, 2) - target.block<2, 1>(0, 2)).norm() < tol &&
             angle2(target.topLeftCorner<2, 2>().transpose() * x.topLeftCorner<2, 2>()) < tol;
    case Group::SE3:
      return (x.block<3, 1>(0, 3) - target.block<3, 1>(0, 3)).norm() < tol &&
             angle3(target.topLeftCorner<3, 3>().transpose() * x.topLeftCorner<3, 3>()) < tol;
    case Group::S2: {
      const Eigen::Vector3d p = x.col(0).head<3>(), t = target.col(0).head<3>();
      return std::atan2(p.cross(t).norm(), p.dot(t)) < tol;
    }
  }
  return false;
}

void check_options(const RolloutOptions& o) {
  if (!(std::isfinite(o.dt) && o.dt > 0)) throw DomainError("rollout: dt must be finite and > 0");
  if (o.steps < 0) throw DomainError("rollout: steps must be >= 0");
  if (!(std::isfinite(o.tolerance) && o.tolerance >= 0)) throw DomainError("rollout: tolerance must be finite and >= 0");
  if (!(std::isfinite(o.max_step) && o.max_step >= 0)) throw DomainError("rollout: max_step must be finite and >= 0");
  if (o.max_substeps < 1) throw DomainError("rollout: max_substeps must be >= 1");
  if (o.keep_every < 0) throw DomainError("rollout: keep_every must be >= 0");
}

// A pose row-major in a caller's buffer <-> the column-major pose the kernels take.
void load(const FieldModel& m, const double* p, Pose& x) noexcept {
  for (int i = 0; i < m.rows; ++i)
    for (int j = 0; j < m.cols; ++j) x(i, j) = p[i * m.cols + j];
}
void store(const FieldModel& m, const Pose& x, double* out) noexcept {
  for (int i = 0; i < m.rows; ++i)
    for (int j = 0; j < m.cols; ++j) out[i * m.cols + j] = x(i, j);
}

struct Job {
  const VectorField& field;
  const FieldModel& m;
  const Frame& frame;
  const Eigen::MatrixXd& target;
  const RolloutOptions& opt;
  const double* poses;
  const ModulatedField* modulation;  // null: the field alone
  RolloutResult& res;
};

// Integrates starts [begin, end) with one Workspace.
void integrate(const Job& job, std::size_t begin, std::size_t end) {
  const FieldModel& m = job.m;
  const RolloutOptions& o = job.opt;
  RolloutResult& r = job.res;
  const std::size_t per = static_cast<std::size_t>(m.rows) * m.cols, batch = r.batch;
  VectorField::Workspace ws(job.field);
  Pose x(m.rows, m.cols);
  Vector v;
  const double eps = 1e-12 * o.dt;
  for (std::size_t s = begin; s < end; ++s) {
    load(m, job.poses + s * per, x);
    double speed = 0, arrival = std::numeric_limits<double>::infinity();
    double clearance = std::numeric_limits<double>::infinity();
    bool bad = false, done = false;
    if (o.tolerance > 0 && arrived(m, job.target, x, o.tolerance)) {
      arrival = 0;
      done = o.stop_on_arrival;
    }
    std::size_t kept = 0;
    if (o.keep_every > 0) store(m, x, r.path.data() + (kept++ * batch + s) * per);
    long k = 0;
    for (; k < o.steps && !done; ++k) {
      double remaining = o.dt;
      for (int sub = 0; sub < (o.max_step > 0 ? o.max_substeps : 1) && remaining > eps; ++sub) {
        if (detail::check_pose(m, x).fault != Fault::None) {
          bad = true;
          break;
        }
        FieldKernels::velocity(m, ws, x, job.frame, v);
        // Sub-steps follow the field's own speed: a modulation slows the tool near an obstacle, and a step sized by
        // that slower speed would be longer, as long as the one that could cross the boundary.
        const double pace = v.norm();
        if (job.modulation) clearance = std::min(clearance, job.modulation->modulate(x, v));
        if (!v.allFinite()) {
          bad = true;
          break;
        }
        speed = std::max(speed, v.norm());
        const double h = o.max_step > 0 ? std::min(remaining, o.max_step / std::max(pace, 1e-300)) : remaining;
        move(m, v, h, x);
        remaining -= h;
      }
      if (bad) break;
      if (o.tolerance > 0 && std::isinf(arrival) && arrived(m, job.target, x, o.tolerance)) {
        arrival = o.dt * static_cast<double>(k + 1);
        done = o.stop_on_arrival;
      }
      if (o.keep_every > 0 && (k + 1) % o.keep_every == 0) store(m, x, r.path.data() + (kept++ * batch + s) * per);
    }
    r.steps_taken[s] = k;
    for (; kept < r.kept; ++kept) store(m, x, r.path.data() + (kept * batch + s) * per);  // stays where it stopped
    store(m, x, r.final_poses.data() + s * per);
    r.arrival_time[s] = arrival;
    r.max_speed[s] = speed;
    r.non_finite[s] = bad ? 1 : 0;
    if (job.modulation) r.min_clearance[s] = std::min(clearance, job.modulation->unchecked_clearance(x));
  }
}

}  // namespace

namespace detail {

RolloutResult rollout_batch(const VectorField& field, const FieldModel& m, const Frame& frame,
                            const Eigen::MatrixXd& target, const double* poses, std::size_t batch,
                            const RolloutOptions& opt, const ModulatedField* modulation) {
  check_options(opt);
  if (batch > 0 && !poses) throw ShapeError("rollout: null buffer");
  const std::size_t per = static_cast<std::size_t>(m.rows) * m.cols;
  Pose x(m.rows, m.cols);
  for (std::size_t i = 0; i < batch; ++i) {  // every start valid before anything runs
    load(m, poses + i * per, x);
    detail::throw_if_bad(m, detail::check_pose(m, x), "rollout: start " + std::to_string(i));
  }
  RolloutResult res;
  res.batch = batch;
  res.final_poses.resize(batch * per);
  res.arrival_time.resize(batch);
  res.max_speed.resize(batch);
  res.non_finite.resize(batch);
  res.steps_taken.resize(batch);
  if (modulation) res.min_clearance.resize(batch);
  if (opt.keep_every > 0) {
    res.kept = 1 + static_cast<std::size_t>(opt.steps / opt.keep_every);
    res.path.resize(res.kept * batch * per);
  }
  if (batch == 0) return res;

  std::size_t n = opt.threads > 0 ? static_cast<std::size_t>(opt.threads) : std::max(1u, std::thread::hardware_concurrency());
  n = std::min(n, batch);
  const Job job{field, m, frame, target, opt, poses, modulation, res};
  std::vector<std::exception_ptr> errors(n);
  auto work = [&](std::size_t t) {
    try {
      // interleaved blocks of 16 starts: slow starts (those that never arrive) spread over the threads
      for (std::size_t b = t * 16; b < batch; b += n * 16) integrate(job, b, std::min(batch, b + 16));
    } catch (...) {
      errors[t] = std::current_exception();
    }
  };
  if (n == 1) {
    work(0);
  } else {
    std::vector<std::thread> pool;
    pool.reserve(n);
    for (std::size_t t = 0; t < n; ++t) pool.emplace_back(work, t);
    for (std::thread& th : pool) th.join();
  }
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
  return res;
}

}  // namespace detail

RolloutResult VectorField::rollout(const double* poses, std::size_t batch, const RolloutOptions& opt) const {
  return detail::rollout_batch(*this, *m_, m_->frame, m_->target, poses, batch, opt, nullptr);
}

RolloutResult VectorField::rollout(const double* poses, std::size_t batch, const RolloutOptions& opt,
                                   const PoseRef& target) const {
  const Frame frame = detail::checked_frame(*m_, target);
  const Eigen::MatrixXd t = target;
  return detail::rollout_batch(*this, *m_, frame, t, poses, batch, opt, nullptr);
}

}  // namespace liesvf
