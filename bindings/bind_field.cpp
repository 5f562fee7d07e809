// liesvf.VectorField (cpp/include/liesvf/field/vector_field.hpp; math in docs/conventions.md) and its SE(3)
// TaskSpaceField adapter. Pose arguments are numpy arrays of the group's shape (SO2 2x2, SO3 3x3, SE2 3x3,
// SE3 4x4, S2 (3,)) with optional leading batch dimensions: `field(x[..., 4, 4]) -> [..., 6]`.
// Errors: wrong shape -> ShapeError, NaN/inf or non-orthonormal -> DomainError (both ValueError), bad file ->
// FormatError / ModelError (ValueError), missing file -> IoError (OSError).
//
// TaskSpaceField: the base class is defined once (bind_task_space_field, here); registered by bind_field (which
// module.cpp calls first) it also gets a constructor TaskSpaceField(VectorField) and an implicit conversion
// VectorField -> TaskSpaceField, so a VectorField can be passed wherever a C++ function takes a
// std::shared_ptr<TaskSpaceField> (e.g. VelocityController(robot, field)).
// eigen.h: TaskSpaceField returns Eigen types; every TU that converts them must see the same casters (ODR)
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <memory>
#include <string>
#include <vector>

#include "bindings.hpp"
#include "field_arrays.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/task_adapters.hpp"
#include "liesvf/field/task_field.hpp"
#include "liesvf/field/vector_field.hpp"

namespace py = pybind11;
using liesvf::VectorField;

namespace liesvf_py {
namespace {

// Applies fn(workspace, pose, target, out) to every pose of a batch; the result has shape lead + item_out.
template <class Fn>
py::array map_poses(const VectorField& f, const py::object& x, const py::object& target, const Shape& item_out,
                    Fn fn) {
  const Batch b = as_batch(x, pose_shape(f), "pose");
  const Eigen::MatrixXd T = target_or_default(f, target);
  py::ssize_t per_out = 1;
  for (py::ssize_t s : item_out) per_out *= s;
  Array out(concat(b.lead, item_out));
  double* o = out.mutable_data();
  const double* in = b.a.data();
  const py::ssize_t per_in = static_cast<py::ssize_t>(f.pose_rows()) * f.pose_cols();
  VectorField::Workspace ws(f);
  for (py::ssize_t i = 0; i < b.n; ++i) {
    try {
      fn(ws, pose_at(f, in + i * per_in), T, o + i * per_out);
    } catch (const liesvf::DomainError& e) {
      if (b.lead.empty()) throw;
      throw liesvf::DomainError("pose " + std::to_string(i) + " of the batch: " + e.what());
    }
  }
  return std::move(out);
}

py::array velocities(const VectorField& f, const py::object& x, const py::object& target, int threads) {
  const Batch b = as_batch(x, pose_shape(f), "pose");
  const Eigen::MatrixXd T = target_or_default(f, target);
  Array out(concat(b.lead, {f.velocity_dim()}));
  double* o = out.mutable_data();
  const double* in = b.a.data();
  {
    py::gil_scoped_release release;  // b.a keeps the input alive; the evaluation touches no Python object
    f.evaluate(in, static_cast<std::size_t>(b.n), o, T, threads);
  }
  return std::move(out);
}

// VectorField::rollout on a batch of starts [..., *pose_shape]: the result's arrays keep the leading shape.
py::object rollout(const VectorField& f, const py::object& x0, double dt, long steps, double tol,
                   bool stop_on_arrival, double max_step, int max_substeps, long keep_every,
                   const py::object& target, int threads) {
  const Batch b = as_batch(x0, pose_shape(f), "x0");
  const Eigen::MatrixXd T = target_or_default(f, target);
  const liesvf::RolloutOptions o =
      rollout_options(dt, steps, tol, stop_on_arrival, max_step, max_substeps, keep_every, threads);
  liesvf::RolloutResult r;
  {
    py::gil_scoped_release release;
    r = f.rollout(b.a.data(), static_cast<std::size_t>(b.n), o, T);
  }
  return rollout_dict(pose_shape(f), b, r);
}

Eigen::VectorXd tangent(const VectorField& f, const py::object& v, const char* what) {
  const Array a = as_array(v, what);
  if (a.ndim() != 1 || a.shape(0) != f.dim())
    throw liesvf::ShapeError(std::string(what) + ": expected shape (" + std::to_string(f.dim()) + ",)");
  return Eigen::Map<const Eigen::VectorXd>(a.data(), f.dim());
}

py::array to_numpy(const Eigen::MatrixXd& M, bool as_vector) {
  if (as_vector) {
    Array out(Shape{static_cast<py::ssize_t>(M.size())});
    for (Eigen::Index i = 0; i < M.size(); ++i) out.mutable_data()[i] = M(i);
    return std::move(out);
  }
  Array out(Shape{M.rows(), M.cols()});
  for (Eigen::Index r = 0; r < M.rows(); ++r)
    for (Eigen::Index c = 0; c < M.cols(); ++c) out.mutable_data()[r * M.cols() + c] = M(r, c);
  return std::move(out);
}

void copy_out(const Eigen::MatrixXd& M, double* o) {  // row-major
  for (Eigen::Index r = 0; r < M.rows(); ++r)
    for (Eigen::Index c = 0; c < M.cols(); ++c) o[r * M.cols() + c] = M(r, c);
}

Eigen::Matrix4d to_pose4(const py::handle& obj, const char* what) {
  const Array a = as_array(obj, what);
  if (a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4) throw liesvf::ShapeError(std::string(what) + " must be a 4x4 array");
  Eigen::Matrix4d H;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) H(r, c) = a.at(r, c);
  return H;
}


}  // namespace

TaskSpaceFieldClass bind_task_space_field(py::module_& m) {
  TaskSpaceFieldClass cls(
      m, "TaskSpaceField",
      "A task-space field: pose (4x4, base frame) and target -> twist [p_dot; omega_world] (docs/conventions.md).");
  cls.def(
         "twist",
         [](liesvf::TaskSpaceField& f, const py::object& pose, const py::object& target) {
           const Eigen::Matrix4d X = to_pose4(pose, "pose");
           const Eigen::Matrix4d H = target.is_none() ? f.default_target() : to_pose4(target, "target");
           liesvf::Vector6d xi;
           if (!f.twist(X, H, xi)) throw liesvf::DomainError("TaskSpaceField.twist: no finite twist at this pose");
           return Eigen::VectorXd(xi);
         },
         py::arg("pose"), py::arg("target") = py::none(),
         "[p_dot; omega_world] (6,) at pose toward target (default: the field's own target).")
      .def_property_readonly("default_target", &liesvf::TaskSpaceField::default_target);
  return cls;
}

void bind_field(py::module_& m) {
  const bool own_base = py::detail::get_type_info(typeid(liesvf::TaskSpaceField)) == nullptr;
  if (own_base)
    bind_task_space_field(m).def(py::init([](const VectorField& f) { return liesvf::make_task_field(f); }),
                                 py::arg("field"),
                                 "The SE(3) or SE(2) VectorField `field` as a task-space field (ModelError for other "
                                 "groups).");

  py::class_<VectorField> cls(m, "VectorField", R"doc(
A learned stable vector field (file written by liesvf.models.StableVectorField.export), evaluated in C++.

Poses have the group's shape (SO2 2x2, SO3 3x3, SE2 3x3, SE3 4x4, S2 (3,)), optionally with leading batch
dimensions; velocities follow docs/conventions.md (SE3: [p_dot; omega_world], S2: an ambient tangent 3-vector).
`target` (optional everywhere) replaces the stored goal. Immutable and thread-safe.
)doc");
  cls.def_static(
         "load", [](const py::object& path) { return VectorField::load(read_path(path)); }, py::arg("path"),
         "Read and validate a field file (the Lipschitz certificate is re-checked). OSError if unreadable, "
         "ValueError (FormatError / ModelError) if invalid.")
      .def_static(
          "from_bytes",
          [](const py::bytes& data) {
            const std::string s = data;
            return VectorField::from_bytes(s);
          },
          py::arg("data"), "As load, from the file's bytes.")
      .def(
          "__call__",
          [](const VectorField& f, const py::object& x, const py::object& target) { return velocities(f, x, target, 1); },
          py::arg("x"), py::arg("target") = py::none(), "Velocity [..., m] at poses x [..., *pose_shape].")
      .def(
          "velocity",
          [](const VectorField& f, const py::object& x, const py::object& target) { return velocities(f, x, target, 1); },
          py::arg("x"), py::arg("target") = py::none(), "Same as calling the field.")
      .def("evaluate", &velocities, py::arg("x"), py::arg("target") = py::none(), py::arg("threads") = 0,
           "Velocities [..., m] of a batch of poses [..., *pose_shape], on `threads` C++ threads (0: all cores), "
           "without the GIL.")
      .def("rollout", &rollout, py::arg("x0"), py::arg("dt"), py::arg("steps"), py::kw_only(), py::arg("tol") = 0.0,
           py::arg("stop_on_arrival") = true, py::arg("max_step") = 0.0, py::arg("max_substeps") = 1000,
           py::arg("keep_every") = 0, py::arg("target") = py::none(), py::arg("threads") = 0,
           "Integrate starts x0 [..., *pose_shape] by `steps` explicit steps of `dt` of the group's exact motion "
           "(cpp/include/liesvf/field/rollout.hpp), in C++ on `threads` threads (0: all cores), without the GIL. "
           "tol > 0: a start arrives within tol (m and rad) of the target, and stops there with stop_on_arrival. "
           "max_step > 0: sub-steps of at most max_step each. keep_every = k > 0: the start and every k-th state. "
           "Returns a dict: final [..., *pose_shape], arrival_time [...] (s; inf: never), max_speed [...], "
           "non_finite [...] (bool: frozen where the velocity became non-finite), steps_taken [...], path "
           "[kept, ..., *pose_shape] or None.")
      .def(
          "chart",
          [](const VectorField& f, const py::object& x, const py::object& target) {
            return map_poses(f, x, target, {f.dim()},
                             [&](VectorField::Workspace&, const Eigen::MatrixXd& p, const Eigen::MatrixXd& T, double* o) {
                               copy_out(f.chart(p, T), o);
                             });
          },
          py::arg("x"), py::arg("target") = py::none(), "z = chart(x) [..., d] (metres, radians).")
      .def(
          "latent",
          [](const VectorField& f, const py::object& x, const py::object& target) {
            return map_poses(f, x, target, {f.dim()},
                             [&](VectorField::Workspace& ws, const Eigen::MatrixXd& p, const Eigen::MatrixXd& T, double* o) {
                               copy_out(f.latent(ws, p, T), o);
                             });
          },
          py::arg("x"), py::arg("target") = py::none(),
          "y - y* = D (F(D^-1 chart(x)) - F(0)) [..., d] (y* = 0 for the Euler flow).")
      .def(
          "potential",
          [](const VectorField& f, const py::object& x, const py::object& target) -> py::object {
            py::array r = map_poses(f, x, target, {},
                                    [&](VectorField::Workspace& ws, const Eigen::MatrixXd& p, const Eigen::MatrixXd& T,
                                        double* o) { *o = f.potential(ws, p, T); });
            if (r.ndim() == 0) return py::float_(*static_cast<const double*>(r.data()));
            return std::move(r);
          },
          py::arg("x"), py::arg("target") = py::none(),
          "1/2 |y - y*|^2 (a float for one pose, [...] for a batch): d/dt potential <= -2 sigma kappa potential.")
      .def(
          "flow_jacobian",
          [](const VectorField& f, const py::object& x, const py::object& target) {
            return map_poses(f, x, target, {f.dim(), f.dim()},
                             [&](VectorField::Workspace& ws, const Eigen::MatrixXd& p, const Eigen::MatrixXd& T, double* o) {
                               copy_out(f.flow_jacobian(ws, p, T), o);
                             });
          },
          py::arg("x"), py::arg("target") = py::none(), "J_F [..., d, d] at u = D^-1 chart(x) (normalised coordinates).")
      .def(
          "flow",
          [](const VectorField& f, const py::object& u, bool jacobian) -> py::object {
            VectorField::Workspace ws(f);
            VectorField::Matrix J;
            const Eigen::VectorXd F = f.flow(ws, tangent(f, u, "u"), jacobian ? &J : nullptr);
            if (!jacobian) return to_numpy(F, true);
            return py::make_tuple(to_numpy(F, true), to_numpy(J, false));
          },
          py::arg("u"), py::arg("jacobian") = false, "F(u) (d,) in normalised coordinates, or (F(u), J_F(u)).")
      .def(
          "inverse_flow",
          [](const VectorField& f, const py::object& v, double tol, int max_iter) {
            VectorField::Workspace ws(f);
            return to_numpy(f.inverse_flow(ws, tangent(f, v, "f"), tol, max_iter), true);
          },
          py::arg("f"), py::arg("tol") = 1e-15, py::arg("max_iter") = 10000,
          "F^-1 (d,) in normalised coordinates (fixed-point iteration per Euler step; exact for the spline flow, "
          "which ignores tol and max_iter).")
      .def(
          "chart_velocity",
          [](const VectorField& f, const py::object& z) {
            VectorField::Workspace ws(f);
            return to_numpy(f.chart_velocity(ws, tangent(f, z, "z")), true);
          },
          py::arg("z"), "z_dot = -D J_F^-1 sigma K (F(D^-1 z) - F(0)) (d,).")
      .def("task_field", &liesvf::make_task_field,
           "This SE(3) or SE(2) field as a TaskSpaceField for VelocityController (ModelError for other groups).")
      .def_property_readonly("group", [](const VectorField& f) { return std::string(liesvf::group_name(f.group())); })
      .def_property_readonly("target", [](const VectorField& f) {
        return to_numpy(f.target(), f.group() == liesvf::Group::S2);
      })
      .def_property_readonly("dim", &VectorField::dim, "tangent dimension d")
      .def_property_readonly("velocity_dim", &VectorField::velocity_dim)
      .def_property_readonly("position_dim", &VectorField::position_dim)
      .def_property_readonly("pose_shape", [](const VectorField& f) {
        py::tuple t(pose_shape(f).size());
        for (std::size_t i = 0; i < pose_shape(f).size(); ++i) t[i] = pose_shape(f)[i];
        return t;
      })
      .def_property_readonly(
          "flow_type",
          [](const VectorField& f) {
            return std::string(f.flow_type() == liesvf::FlowType::Spline ? "spline" : "euler");
          },
          "'euler' (K Euler steps) or 'spline' (spline coupling layers)")
      .def_property_readonly("flow_layers", &VectorField::flow_layers,
                             "the spline coupling layers (spline), the Euler steps (euler)")
      .def_property_readonly("spline_bins", &VectorField::spline_bins, "bins of every spline (0 for the Euler flow)")
      .def_property_readonly(
          "conditioning",
          [](const VectorField& f) {
            const liesvf::ConditioningBounds& c = f.conditioning();
            py::dict d;
            d["slope_min"] = c.slope_min;
            d["slope_max"] = c.slope_max;
            d["det_min"] = c.det_min;
            d["det_max"] = c.det_max;
            d["sigma_min"] = c.sigma_min;
            d["sigma_max"] = c.sigma_max;
            return d;
          },
          "certified bounds on J_F over the domain: {slope,det,sigma}_{min,max} (sigma: singular values, det: "
          "|det J_F|, slope: per layer / Euler step)")
      .def_property_readonly("steps", &VectorField::steps, "Euler steps (0 for the spline flow)")
      .def_property_readonly("dt", &VectorField::dt, "1 / steps (0 for the spline flow)")
      .def_property_readonly("hidden", &VectorField::hidden,
                             "hidden widths of psi (euler) or of every conditioner (spline)")
      .def_property_readonly("kappa", &VectorField::kappa, "the slowest latent rate min_i K_i")
      .def_property_readonly(
          "latent_rates", [](const VectorField& f) { return to_numpy(Eigen::VectorXd(f.latent_rates()), true); },
          "K (d,): y_dot = -sigma(y) K y")
      .def_property_readonly("latent_speed", &VectorField::latent_speed,
                             "v of sigma(y) = (1 + |K y|^2 / v^2)^-1/2; inf when the field has no speed limit")
      .def_property_readonly(
          "speed_range",
          [](const VectorField& f) -> py::object {
            if (!f.has_speed_factor()) return py::none();
            return py::make_tuple(f.speed_range()[0], f.speed_range()[1]);
          },
          "(s_min, s_max) of the learned speed factor s(y) (y_dot = -s(y) sigma(y) K y), or None without one")
      .def_property_readonly("psi_scale", &VectorField::psi_scale, "s (0 for the spline flow)")
      .def_property_readonly("gamma", &VectorField::gamma,
                             "dt psi_scale L_alpha: the certified bound on dt Lip(h) (0 for the spline flow)")
      .def_property_readonly("lipschitz_alpha", &VectorField::lipschitz_alpha)
      .def_property_readonly("chart_scale",
                             [](const VectorField& f) { return to_numpy(Eigen::VectorXd(f.chart_scale()), true); })
      .def_property_readonly("metadata", &VectorField::metadata)
      .def("__repr__", [](const VectorField& f) {
        std::string h;
        for (std::size_t i = 0; i < f.hidden().size(); ++i) h += (i ? "," : "") + std::to_string(f.hidden()[i]);
        const std::string flow = f.flow_type() == liesvf::FlowType::Spline
                                     ? "spline layers=" + std::to_string(f.flow_layers()) +
                                           " bins=" + std::to_string(f.spline_bins())
                                     : "steps=" + std::to_string(f.steps());
        return "<liesvf.VectorField " + std::string(liesvf::group_name(f.group())) + " hidden=[" + h + "] " + flow +
               ">";
      });

  py::class_<liesvf::SE3FieldAdapter, liesvf::TaskSpaceField, std::shared_ptr<liesvf::SE3FieldAdapter>>(
      m, "SE3FieldAdapter", "An SE(3) VectorField as a TaskSpaceField (one per controller: it owns a workspace).")
      .def(py::init<const VectorField&>(), py::arg("field"))
      .def_property_readonly("field", &liesvf::SE3FieldAdapter::field);

  py::class_<liesvf::SE2FieldAdapter, liesvf::TaskSpaceField, std::shared_ptr<liesvf::SE2FieldAdapter>>(
      m, "SE2FieldAdapter",
      "An SE(2) VectorField as a TaskSpaceField for a planar arm: the 4x4 pose is projected onto SE(2) (x, y, yaw "
      "about z; docs/conventions.md) and the twist is [x_dot, y_dot, 0, 0, 0, theta_dot]. One per controller.")
      .def(py::init<const VectorField&>(), py::arg("field"))
      .def_property_readonly("field", &liesvf::SE2FieldAdapter::field)
      .def_static(
          "project",
          [](const py::object& pose) {
            Eigen::Matrix3d x;
            if (!liesvf::SE2FieldAdapter::project(to_pose4(pose, "pose"), x))
              throw liesvf::DomainError("SE2FieldAdapter.project: not a rigid 4x4 pose with a heading in the plane");
            return to_numpy(Eigen::MatrixXd(x), false);
          },
          py::arg("pose"), "The 3x3 SE(2) pose the adapter uses for a 4x4 pose.");

  m.def("make_task_field", &liesvf::make_task_field, py::arg("field"),
        "An SE(3) or SE(2) VectorField as a TaskSpaceField (ModelError for other groups).");

  m.def(
      "group_facts",
      [] {
        py::dict table;
        for (liesvf::Group g : liesvf::kGroups) {
          const liesvf::GroupFacts f = liesvf::group_facts(g);
          py::dict row;
          row["tangent_dim"] = f.tangent_dim;
          row["velocity_dim"] = f.velocity_dim;
          row["position_dim"] = f.position_dim;
          row["pose_shape"] = f.pose_cols == 1 ? py::tuple(py::make_tuple(f.pose_rows))
                                               : py::tuple(py::make_tuple(f.pose_rows, f.pose_cols));
          row["lipschitz_alpha"] = f.lipschitz_alpha;
          table[liesvf::group_name(g)] = row;
        }
        return table;
      },
      "{group name: {tangent_dim, velocity_dim, position_dim, pose_shape, lipschitz_alpha}}, in the order of the "
      "C++ enum: the group table of cpp/src/field/groups.cpp (liesvf.groups is built from it).");

  if (own_base) py::implicitly_convertible<VectorField, liesvf::TaskSpaceField>();
}

}  // namespace liesvf_py
