// liesvf.ModulatedField (cpp/include/liesvf/field/modulated_field.hpp): a VectorField composed with a Scene's
// obstacle avoidance. Poses as for VectorField (field_arrays.hpp); errors: ShapeError / DomainError (ValueError)
// for bad poses or options, ModelError (ValueError) for a group without position or a target inside an obstacle.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "bindings.hpp"
#include "field_arrays.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/modulated_field.hpp"
#include "liesvf/scene/scene.hpp"

namespace liesvf_py {
namespace {

using liesvf::ModulatedField;

// Modulated velocities [..., m] of poses [..., *pose_shape]: the field's batch evaluation, then each modulated.
py::array velocities(const ModulatedField& mf, const py::object& x, const py::object& target, int threads) {
  const VectorField& f = mf.field();
  const Batch b = as_batch(x, pose_shape(f), "pose");
  const Eigen::MatrixXd T = target_or_default(f, target);
  if (!target.is_none()) mf.check_target(T);
  Array out(concat(b.lead, {f.velocity_dim()}));
  double* o = out.mutable_data();
  const double* in = b.a.data();
  const py::ssize_t per = static_cast<py::ssize_t>(f.pose_rows()) * f.pose_cols();
  {
    py::gil_scoped_release release;
    f.evaluate(in, static_cast<std::size_t>(b.n), o, T, threads);  // validates every pose
    VectorField::Vector v(f.velocity_dim());
    for (py::ssize_t i = 0; i < b.n; ++i) {
      const Eigen::MatrixXd pose = pose_at(f, in + i * per);
      v = Eigen::Map<const Eigen::VectorXd>(o + i * f.velocity_dim(), f.velocity_dim());
      mf.modulate(pose, v);
      Eigen::Map<Eigen::VectorXd>(o + i * f.velocity_dim(), f.velocity_dim()) = v;
    }
  }
  return std::move(out);
}

py::object clearances(const ModulatedField& mf, const py::object& x) {
  const VectorField& f = mf.field();
  const Batch b = as_batch(x, pose_shape(f), "pose");
  const py::ssize_t per = static_cast<py::ssize_t>(f.pose_rows()) * f.pose_cols();
  Array out(b.lead);
  for (py::ssize_t i = 0; i < b.n; ++i) {
    try {
      out.mutable_data()[i] = mf.clearance(pose_at(f, b.a.data() + i * per));
    } catch (const liesvf::DomainError& e) {
      if (b.lead.empty()) throw;
      throw liesvf::DomainError("pose " + std::to_string(i) + " of the batch: " + e.what());
    }
  }
  if (b.lead.empty()) return py::float_(out.data()[0]);
  return std::move(out);
}

py::object rollout(const ModulatedField& mf, const py::object& x0, double dt, long steps, double tol,
                   bool stop_on_arrival, double max_step, int max_substeps, long keep_every,
                   const py::object& target, int threads) {
  const VectorField& f = mf.field();
  const Batch b = as_batch(x0, pose_shape(f), "x0");
  const liesvf::RolloutOptions o =
      rollout_options(dt, steps, tol, stop_on_arrival, max_step, max_substeps, keep_every, threads);
  liesvf::RolloutResult r;
  if (target.is_none()) {
    py::gil_scoped_release release;
    r = mf.rollout(b.a.data(), static_cast<std::size_t>(b.n), o);
  } else {
    const Eigen::MatrixXd T = target_or_default(f, target);
    py::gil_scoped_release release;
    r = mf.rollout(b.a.data(), static_cast<std::size_t>(b.n), o, T);
  }
  return rollout_dict(pose_shape(f), b, r);
}

}  // namespace

void bind_modulated_field(py::module_& m) {
  py::class_<ModulatedField>(m, "ModulatedField", R"doc(
A VectorField composed with obstacle avoidance (docs/composition.md): near the obstacles of a Scene the tool
point's velocity towards them is removed (dynamical-system modulation), fully on their boundary (kept at the scene's
margin plus tool_radius), not at all beyond `influence` metres of clearance, where the learned field is unchanged;
the rotation part is the field's. SE3, SE2 (the plane z = 0) and S2 (the scene in the sphere's ambient space: a
sphere obstacle centred on the unit sphere forbids a cap). Immutable and thread-safe.
)doc")
      .def(py::init([](const VectorField& field, const liesvf::Scene& scene, double tool_radius, double influence) {
             liesvf::ModulationOptions o;
             o.tool_radius = tool_radius;
             o.influence = influence;
             return ModulatedField(field, scene, o);
           }),
           py::arg("field"), py::arg("scene"), py::kw_only(), py::arg("tool_radius") = 0.0, py::arg("influence") = 0.1,
           "ModelError for SO2 / SO3 fields or a target whose clearance is <= 0; DomainError for a negative "
           "tool_radius or an influence <= 0.")
      .def(
          "__call__",
          [](const ModulatedField& mf, const py::object& x, const py::object& target) {
            return velocities(mf, x, target, 1);
          },
          py::arg("x"), py::arg("target") = py::none(), "Modulated velocity [..., m] at poses x [..., *pose_shape].")
      .def("evaluate", &velocities, py::arg("x"), py::arg("target") = py::none(), py::arg("threads") = 0,
           "As calling the field, the learned field evaluated on `threads` C++ threads (0: all cores).")
      .def("clearance", &clearances, py::arg("x"),
           "The tool point's clearance (m): signed distance to the nearest obstacle minus margin and tool_radius "
           "(a float for one pose, [...] for a batch; +inf for an empty scene).")
      .def("rollout", &rollout, py::arg("x0"), py::arg("dt"), py::arg("steps"), py::kw_only(), py::arg("tol") = 0.0,
           py::arg("stop_on_arrival") = true, py::arg("max_step") = 0.0, py::arg("max_substeps") = 1000,
           py::arg("keep_every") = 0, py::arg("target") = py::none(), py::arg("threads") = 0,
           "VectorField.rollout of the modulated field; the dict also holds min_clearance [...], the least "
           "clearance met on each start's path.")
      .def_property_readonly("field", &ModulatedField::field)
      .def_property_readonly("scene", &ModulatedField::scene)
      .def_property_readonly("tool_radius", [](const ModulatedField& mf) { return mf.options().tool_radius; })
      .def_property_readonly("influence", [](const ModulatedField& mf) { return mf.options().influence; })
      .def_property_readonly("target_clearance", &ModulatedField::target_clearance,
                             "Clearance of the field's target (m): where it is >= influence the field is unchanged "
                             "around the target.");
}

}  // namespace liesvf_py
