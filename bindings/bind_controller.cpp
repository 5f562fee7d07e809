// liesvf.VelocityController, liesvf.LogLinearField, liesvf.Fault, liesvf.ControllerParams and the simulation
// loop (cpp/include/liesvf/control/controller.hpp, sim.hpp; docs/conventions.md for the twist [p_dot; omega_world]).
//
// Fields: any C++ TaskSpaceField bound with holder std::shared_ptr and base TaskSpaceField (the base class is
// defined once, bind_task_space_field in bind_field.cpp) can be passed as `field`.
// PythonTaskSpaceField: a TaskSpaceField implemented in Python (subclass it, override twist(pose, target)), for
// offline simulation of torch-only models (baselines). Not real-time: every call takes the GIL and allocates.
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "bindings.hpp"
#include "liesvf/control/controller.hpp"
#include "liesvf/control/rate_loop.hpp"
#include "liesvf/control/robot.hpp"
#include "liesvf/control/sim.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/analytic_field.hpp"
#include "liesvf/field/task_field.hpp"

namespace py = pybind11;

namespace liesvf_py {
namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

// A time in seconds; anything that is not a real number is a TypeError (not pybind11's RuntimeError).
double to_seconds(const py::handle& obj, const char* what) {
  if (!py::isinstance<py::float_>(obj) && !py::isinstance<py::int_>(obj) &&
      !py::hasattr(obj, "__float__")) {
    throw py::type_error(std::string(what) + " must be a number of seconds");
  }
  if (py::isinstance<py::str>(obj) || py::isinstance<py::bytes>(obj))
    throw py::type_error(std::string(what) + " must be a number of seconds");
  return py::float_(py::reinterpret_borrow<py::object>(obj)).cast<double>();
}

Eigen::Matrix4d to_pose(const py::handle& obj, const char* what) {
  const Array a = Array::ensure(obj);
  if (!a || a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
    throw liesvf::ShapeError(std::string(what) + " must be a 4x4 array");
  Eigen::Matrix4d H;
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) H(r, c) = a.at(r, c);
  return H;
}

Eigen::VectorXd to_vector(const py::handle& obj, py::ssize_t n, const char* what) {
  const Array a = Array::ensure(obj);
  if (!a || a.ndim() != 1 || (n >= 0 && a.shape(0) != n))
    throw liesvf::ShapeError(std::string(what) + " must be a 1-D array" +
                             (n >= 0 ? " of " + std::to_string(n) + " entries" : std::string()));
  return Eigen::Map<const Eigen::VectorXd>(a.data(), a.shape(0));
}

py::array_t<double> poses_array(const std::vector<Eigen::Matrix4d>& poses) {
  py::array_t<double> out({static_cast<py::ssize_t>(poses.size()), py::ssize_t(4), py::ssize_t(4)});
  auto o = out.mutable_unchecked<3>();
  for (std::size_t k = 0; k < poses.size(); ++k)
    for (int r = 0; r < 4; ++r)
      for (int c = 0; c < 4; ++c) o(static_cast<py::ssize_t>(k), r, c) = poses[k](r, c);
  return out;
}

// The optional vectors of ControllerParams: None <-> empty ("use the default").
py::object optional_vector(const Eigen::VectorXd& v) {
  return v.size() ? py::cast(v) : py::none();
}
Eigen::VectorXd from_optional(const py::object& o, const char* what) {
  return o.is_none() ? Eigen::VectorXd() : to_vector(o, -1, what);
}

// kwargs -> ControllerParams fields (unknown names: TypeError, like any Python call).
void apply_kwargs(liesvf::ControllerParams& p, const py::kwargs& kw) {
  static const std::map<std::string, std::function<void(liesvf::ControllerParams&, const py::handle&)>> setters = {
      {"damping", [](auto& p, auto v) { p.damping = v.template cast<double>(); }},
      {"singular_threshold", [](auto& p, auto v) { p.singular_threshold = v.template cast<double>(); }},
      {"nullspace_gain", [](auto& p, auto v) { p.nullspace_gain = v.template cast<double>(); }},
      {"limit_avoidance_gain", [](auto& p, auto v) { p.limit_avoidance_gain = v.template cast<double>(); }},
      {"limit_avoidance_zone", [](auto& p, auto v) { p.limit_avoidance_zone = v.template cast<double>(); }},
      {"home", [](auto& p, auto v) { p.home = from_optional(py::reinterpret_borrow<py::object>(v), "home"); }},
      {"velocity_limits",
       [](auto& p, auto v) {
         p.velocity_limits = from_optional(py::reinterpret_borrow<py::object>(v), "velocity_limits");
       }},
      {"velocity_scale", [](auto& p, auto v) { p.velocity_scale = v.template cast<double>(); }},
      {"position_margin", [](auto& p, auto v) { p.position_margin = v.template cast<double>(); }},
      {"period", [](auto& p, auto v) { p.period = v.template cast<double>(); }},
      {"state_timeout", [](auto& p, auto v) { p.state_timeout = v.template cast<double>(); }},
      {"target_timeout", [](auto& p, auto v) { p.target_timeout = v.template cast<double>(); }},
      {"max_linear_speed", [](auto& p, auto v) { p.max_linear_speed = v.template cast<double>(); }},
      {"max_angular_speed", [](auto& p, auto v) { p.max_angular_speed = v.template cast<double>(); }},
  };
  for (const auto& item : kw) {
    const std::string name = py::str(item.first);
    const auto it = setters.find(name);
    if (it == setters.end()) throw py::type_error("VelocityController: unexpected keyword argument '" + name + "'");
    it->second(p, item.second);
  }
}

// Base of Python-implemented fields: the default target is fixed at construction; twist() is what Python overrides
// (an object that does not override it makes the controller fault with field_failed).
class PythonTaskSpaceField : public liesvf::TaskSpaceField {
 public:
  explicit PythonTaskSpaceField(const Eigen::Matrix4d& target) : target_(target) {}
  bool twist(const Eigen::Matrix4d&, const Eigen::Matrix4d&, liesvf::Vector6d&) noexcept override { return false; }
  Eigen::Matrix4d default_target() const override { return target_; }

 private:
  Eigen::Matrix4d target_;
};

// The trampoline: calls the Python override with the GIL held (simulate() runs with the GIL released). The
// controller expects a noexcept field that reports failure by returning false, so a Python exception is reported
// through sys.unraisablehook and becomes `false` (the controller faults: field_failed); so does a result that is
// not 6 finite numbers.
class PyTaskSpaceFieldTrampoline final : public PythonTaskSpaceField {
 public:
  using PythonTaskSpaceField::PythonTaskSpaceField;
  bool twist(const Eigen::Matrix4d& pose, const Eigen::Matrix4d& target, liesvf::Vector6d& out) noexcept override {
    py::gil_scoped_acquire gil;
    try {
      py::function override = py::get_override(static_cast<const PythonTaskSpaceField*>(this), "twist");
      if (!override) return false;
      const Array a = Array::ensure(override(Eigen::Matrix4d(pose), Eigen::Matrix4d(target)));
      if (!a || a.ndim() != 1 || a.shape(0) != 6) return false;
      for (int i = 0; i < 6; ++i) out(i) = a.at(i);
      return out.allFinite();
    } catch (py::error_already_set& e) {
      e.discard_as_unraisable("liesvf.PythonTaskSpaceField.twist");
      return false;
    } catch (...) {
      return false;
    }
  }
};

}  // namespace

void bind_controller(py::module_& m) {
  // the base class may be bound by bind_field already (module.cpp order): register it only once
  if (!py::detail::get_type_info(typeid(liesvf::TaskSpaceField))) bind_task_space_field(m);

  py::class_<liesvf::LogLinearField, liesvf::TaskSpaceField, std::shared_ptr<liesvf::LogLinearField>>(
      m, "LogLinearField",
      "Analytic SE(3) field: p_dot = -gain_pos (p - p_H), omega = -gain_rot R_H Log(R_H^T R) (world frame).")
      .def(py::init([](double gp, double gr, const py::object& target) {
             const Eigen::Matrix4d H = target.is_none() ? Eigen::Matrix4d::Identity() : to_pose(target, "target");
             return std::make_shared<liesvf::LogLinearField>(gp, gr, H);
           }),
           py::arg("gain_pos"), py::arg("gain_rot"), py::arg("target") = py::none())
      .def_property_readonly("gain_pos", &liesvf::LogLinearField::gain_pos)
      .def_property_readonly("gain_rot", &liesvf::LogLinearField::gain_rot)
      .def_property_readonly("target", &liesvf::LogLinearField::default_target)
      .def("__repr__", [](const liesvf::LogLinearField& f) {
        return "LogLinearField(gain_pos=" + std::to_string(f.gain_pos()) + ", gain_rot=" + std::to_string(f.gain_rot()) +
               ")";
      });

  py::class_<PythonTaskSpaceField, liesvf::TaskSpaceField, PyTaskSpaceFieldTrampoline,
             std::shared_ptr<PythonTaskSpaceField>>(
      m, "PythonTaskSpaceField",
      "Subclass in Python to drive VelocityController / simulate with a Python field: call "
      "super().__init__(target) and override twist(pose, target) -> (6,) [p_dot; omega_world] (docs/conventions.md). "
      "An exception or a non-finite / wrongly sized result makes the controller fault (field_failed). Takes the GIL "
      "at every call: for offline simulation, not for a real-time loop.")
      .def(py::init([](const py::object& target) {
             const Eigen::Matrix4d H = target.is_none() ? Eigen::Matrix4d::Identity() : to_pose(target, "target");
             liesvf::detail::check_rigid(H, "PythonTaskSpaceField: target");
             // Held as the base: pybind11 recognises the alias (dynamic type) also for Python subclasses.
             return std::shared_ptr<PythonTaskSpaceField>(std::make_shared<PyTaskSpaceFieldTrampoline>(H));
           }),
           py::arg("target") = py::none());

  py::enum_<liesvf::Fault>(m, "Fault", "Why VelocityController.update returned a zero command (latched).")
      .value("none", liesvf::Fault::None)
      .value("not_configured", liesvf::Fault::NotConfigured)
      .value("state_size", liesvf::Fault::StateSize)
      .value("state_not_finite", liesvf::Fault::StateNotFinite)
      .value("state_stale", liesvf::Fault::StateStale)
      .value("target_stale", liesvf::Fault::TargetStale)
      .value("time_invalid", liesvf::Fault::TimeInvalid)
      .value("field_failed", liesvf::Fault::FieldFailed)
      .value("kinematics_failed", liesvf::Fault::KinematicsFailed)
      .value("command_not_finite", liesvf::Fault::CommandNotFinite);

  py::class_<liesvf::ControllerParams>(m, "ControllerParams",
                                       "VelocityController settings (cpp/include/liesvf/control/controller.hpp). home and "
                                       "velocity_limits: None = mid-point of the limits / the URDF limits.")
      .def(py::init([](const py::kwargs& kw) {
        liesvf::ControllerParams p;
        apply_kwargs(p, kw);
        return p;
      }))
      .def_readwrite("damping", &liesvf::ControllerParams::damping)
      .def_readwrite("singular_threshold", &liesvf::ControllerParams::singular_threshold)
      .def_readwrite("nullspace_gain", &liesvf::ControllerParams::nullspace_gain)
      .def_readwrite("limit_avoidance_gain", &liesvf::ControllerParams::limit_avoidance_gain)
      .def_readwrite("limit_avoidance_zone", &liesvf::ControllerParams::limit_avoidance_zone)
      .def_property(
          "home", [](const liesvf::ControllerParams& p) { return optional_vector(p.home); },
          [](liesvf::ControllerParams& p, const py::object& v) { p.home = from_optional(v, "home"); })
      .def_property(
          "velocity_limits", [](const liesvf::ControllerParams& p) { return optional_vector(p.velocity_limits); },
          [](liesvf::ControllerParams& p, const py::object& v) {
            p.velocity_limits = from_optional(v, "velocity_limits");
          })
      .def_readwrite("velocity_scale", &liesvf::ControllerParams::velocity_scale)
      .def_readwrite("position_margin", &liesvf::ControllerParams::position_margin)
      .def_readwrite("period", &liesvf::ControllerParams::period)
      .def_readwrite("state_timeout", &liesvf::ControllerParams::state_timeout)
      .def_readwrite("target_timeout", &liesvf::ControllerParams::target_timeout)
      .def_readwrite("max_linear_speed", &liesvf::ControllerParams::max_linear_speed)
      .def_readwrite("max_angular_speed", &liesvf::ControllerParams::max_angular_speed);

  m.def("monotonic_seconds", &liesvf::monotonic_seconds,
        "CLOCK_MONOTONIC in seconds: the default clock of VelocityController.update / set_target.");

  py::class_<liesvf::VelocityController>(
      m, "VelocityController",
      "Real-time task-space velocity controller: FK -> field twist -> damped least squares (damping grows as a "
      "singular value of J drops below singular_threshold) -> optional null-space pull to `home` -> joint limits. "
      "Faults (NaN state, stale state/target, field failure) give a zero command and latch until clear_fault().")
      .def(py::init([](const liesvf::Robot& robot, std::shared_ptr<liesvf::TaskSpaceField> field,
                       const py::object& params, const py::kwargs& kw) {
             if (!field) throw liesvf::DomainError("VelocityController: field is None");
             liesvf::ControllerParams p = params.is_none() ? liesvf::ControllerParams{}
                                                           : params.cast<liesvf::ControllerParams>();
             apply_kwargs(p, kw);
             return std::make_unique<liesvf::VelocityController>(robot, std::move(field), p);
           }),
           py::arg("robot"), py::arg("field"), py::arg("params") = py::none(),
           // A Python-implemented field must outlive its Python wrapper's last user reference.
           py::keep_alive<1, 3>(),
           "VelocityController(robot, field, params=None, **overrides): overrides are ControllerParams fields.")
      .def(
          "update",
          [](liesvf::VelocityController& c, const py::object& q, const py::object& t, const py::object& stamp) {
            const Eigen::VectorXd qv = to_vector(q, -1, "q");  // the size is the controller's check (a fault)
            const double now = t.is_none() ? liesvf::monotonic_seconds() : to_seconds(t, "t");
            const double st = stamp.is_none() ? now : to_seconds(stamp, "state_stamp");
            c.update(qv, now, st);
            return Eigen::VectorXd(c.command());
          },
          py::arg("q"), py::arg("t") = py::none(), py::arg("state_stamp") = py::none(),
          "Joint velocities for the measured q at time t (default: monotonic_seconds()); zeros on a fault.")
      .def(
          "set_target",
          [](liesvf::VelocityController& c, const py::object& H, const py::object& t) {
            const Eigen::Matrix4d T = to_pose(H, "target");
            if (t.is_none()) {
              c.set_target(T);
            } else {
              c.set_target(T, to_seconds(t, "t"));
            }
          },
          py::arg("H"), py::arg("t") = py::none(),
          "Hand a new target (4x4) to the loop, stamped t (default: monotonic_seconds()). Thread-safe.")
      .def_property_readonly("fault", &liesvf::VelocityController::fault)
      .def("clear_fault", &liesvf::VelocityController::clear_fault)
      .def_property_readonly("dof", &liesvf::VelocityController::dof)
      // Copies, not views: the controller overwrites these buffers at every update.
      .def_property_readonly("params", [](const liesvf::VelocityController& c) { return c.params(); })
      .def_property_readonly("velocity_limits",
                             [](const liesvf::VelocityController& c) { return Eigen::VectorXd(c.velocity_limits()); })
      .def_property_readonly("command", [](const liesvf::VelocityController& c) { return Eigen::VectorXd(c.command()); })
      .def_property_readonly("pose", [](const liesvf::VelocityController& c) { return Eigen::Matrix4d(c.pose()); })
      .def_property_readonly("target", [](const liesvf::VelocityController& c) { return Eigen::Matrix4d(c.target()); })
      .def_property_readonly("task_twist", [](const liesvf::VelocityController& c) { return Eigen::VectorXd(c.task_twist()); })
      .def_property_readonly("min_singular_value", &liesvf::VelocityController::min_singular_value)
      .def_property_readonly("damping", &liesvf::VelocityController::damping)
      .def_property_readonly("limit_scale", &liesvf::VelocityController::limit_scale)
      .def_property_readonly("locked_joints", &liesvf::VelocityController::locked_joints);

  m.def(
      "_simulate",
      [](liesvf::VelocityController& ctrl, const liesvf::Robot& robot, const py::object& q0, double rate,
         double seconds, double lag, double position_noise, double velocity_noise, std::uint64_t seed, bool clamp,
         const std::vector<std::pair<double, py::object>>& pushes,
         const std::vector<std::pair<double, py::object>>& target_changes, bool stop_on_fault) {
        liesvf::SimParams sp;
        sp.actuator_time_constant = lag;
        sp.position_noise_std = position_noise;
        sp.velocity_noise_std = velocity_noise;
        sp.seed = seed;
        sp.clamp_to_limits = clamp;
        liesvf::Sim sim(robot, to_vector(q0, robot.dof(), "q0"), sp);
        liesvf::SimulateOptions so;
        so.rate = rate;
        so.seconds = seconds;
        so.stop_on_fault = stop_on_fault;
        for (const auto& p : pushes) so.pushes.emplace_back(p.first, to_vector(p.second, robot.dof(), "push"));
        for (const auto& c : target_changes) so.target_changes.emplace_back(c.first, to_pose(c.second, "target"));
        liesvf::Trajectory tr;
        {
          py::gil_scoped_release release;
          tr = liesvf::simulate(ctrl, sim, so);
        }
        py::list faults;
        for (auto f : tr.fault) faults.append(liesvf::to_string(f));
        py::dict out;
        out["t"] = tr.t;
        out["q"] = tr.q;
        out["pose"] = tr.pose;
        out["command"] = tr.command;
        out["position_error"] = tr.position_error;
        out["rotation_error"] = tr.rotation_error;
        out["cycle_time"] = tr.cycle_time;
        out["fault"] = faults;
        out["target"] = poses_array(tr.target);
        return out;
      },
      py::arg("controller"), py::arg("robot"), py::arg("q0"), py::arg("rate"), py::arg("seconds"), py::arg("lag"),
      py::arg("position_noise"), py::arg("velocity_noise"), py::arg("seed"), py::arg("clamp"), py::arg("pushes"),
      py::arg("target_changes"), py::arg("stop_on_fault"),
      "Internal: liesvf.control.simulate's loop (no pacing, GIL released).");
}

}  // namespace liesvf_py
