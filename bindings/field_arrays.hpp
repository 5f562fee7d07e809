#pragma once
// The numpy <-> C++ conversions that the field bindings share (bind_field.cpp, bind_modulated_field.cpp): pose
// batches [..., *pose_shape] as float64 C-order arrays, targets, rollout options and results.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <Eigen/Core>
#include <algorithm>
#include <string>
#include <type_traits>
#include <vector>

#include "liesvf/errors.hpp"
#include "liesvf/field/rollout.hpp"
#include "liesvf/field/vector_field.hpp"

namespace liesvf_py {
namespace py = pybind11;
using liesvf::VectorField;

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Shape = std::vector<py::ssize_t>;

inline Shape pose_shape(const VectorField& f) {
  if (f.group() == liesvf::Group::S2) return {3};
  return {f.pose_rows(), f.pose_cols()};
}

inline std::string shape_str(const Shape& s) {
  std::string out = "(";
  for (std::size_t i = 0; i < s.size(); ++i) out += (i ? ", " : "") + std::to_string(s[i]);
  return out + (s.size() == 1 ? ",)" : ")");
}

inline Array as_array(const py::handle& obj, const char* what) {
  Array a = Array::ensure(obj);
  if (!a) throw liesvf::ShapeError(std::string(what) + ": not convertible to a float64 array");
  return a;
}

// A batch of items with trailing shape `item` (leading dimensions = the batch).
struct Batch {
  Array a;
  Shape lead;
  py::ssize_t n = 1;
};

inline Batch as_batch(const py::handle& obj, const Shape& item, const char* what) {
  Batch b{as_array(obj, what), {}, 1};
  const py::ssize_t nd = b.a.ndim(), k = static_cast<py::ssize_t>(item.size());
  bool ok = nd >= k;
  for (py::ssize_t i = 0; ok && i < k; ++i) ok = b.a.shape(nd - k + i) == item[i];
  if (!ok) {
    Shape got(b.a.shape(), b.a.shape() + nd);
    throw liesvf::ShapeError(std::string(what) + ": expected shape [..., " + shape_str(item).substr(1) + ", got " +
                             shape_str(got));
  }
  for (py::ssize_t i = 0; i < nd - k; ++i) {
    b.lead.push_back(b.a.shape(i));
    b.n *= b.a.shape(i);
  }
  return b;
}

inline Shape concat(Shape a, const Shape& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// One pose (row-major in numpy) as a column-major Eigen matrix.
inline Eigen::MatrixXd pose_at(const VectorField& f, const double* p) {
  Eigen::MatrixXd x(f.pose_rows(), f.pose_cols());
  for (int r = 0; r < f.pose_rows(); ++r)
    for (int c = 0; c < f.pose_cols(); ++c) x(r, c) = p[r * f.pose_cols() + c];
  return x;
}

inline Eigen::MatrixXd target_or_default(const VectorField& f, const py::object& target) {
  if (target.is_none()) return f.target();
  const Array a = as_array(target, "target");
  const Shape want = pose_shape(f);
  Shape got(a.shape(), a.shape() + a.ndim());
  if (got != want) throw liesvf::ShapeError("target: expected shape " + shape_str(want) + ", got " + shape_str(got));
  return pose_at(f, a.data());
}

inline std::string read_path(const py::object& path) {
  return py::str(py::module_::import("os").attr("fspath")(path));
}

inline liesvf::RolloutOptions rollout_options(double dt, long steps, double tol, bool stop_on_arrival, double max_step,
                                              int max_substeps, long keep_every, int threads) {
  liesvf::RolloutOptions o;
  o.dt = dt;
  o.steps = steps;
  o.tolerance = tol;
  o.stop_on_arrival = stop_on_arrival;
  o.max_step = max_step;
  o.max_substeps = max_substeps;
  o.keep_every = keep_every;
  o.threads = threads;
  return o;
}

// A RolloutResult as the dict VectorField.rollout returns (leading shape of the batch b); min_clearance where the
// rollout recorded it.
inline py::dict rollout_dict(const Shape& pose, const Batch& b, const liesvf::RolloutResult& r) {
  auto array = [](const Shape& shape, const auto& v) {
    using T = typename std::decay_t<decltype(v)>::value_type;
    py::array_t<T> a(shape);
    std::copy(v.begin(), v.end(), a.mutable_data());
    return a;
  };
  py::dict out;
  out["final"] = array(concat(b.lead, pose), r.final_poses);
  out["arrival_time"] = array(b.lead, r.arrival_time);
  out["max_speed"] = array(b.lead, r.max_speed);
  out["non_finite"] = array(b.lead, r.non_finite).attr("astype")("bool");
  out["steps_taken"] = array(b.lead, r.steps_taken);
  out["path"] = r.kept ? py::object(array(concat(concat({static_cast<py::ssize_t>(r.kept)}, b.lead), pose), r.path))
                       : py::object(py::none());
  if (!r.min_clearance.empty()) out["min_clearance"] = array(b.lead, r.min_clearance);
  return out;
}

}  // namespace liesvf_py
