// liesvf.Robot: a URDF chain base -> tip with FK and the [v; w] base-frame Jacobian (cpp/include/liesvf/control/robot.hpp,
// docs/conventions.md). q may be batched: [..., dof] -> fk [..., 4, 4], jacobian [..., 6, dof].
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <string>
#include <vector>

#include "bindings.hpp"
#include "liesvf/control/robot.hpp"
#include "liesvf/errors.hpp"

namespace py = pybind11;

namespace liesvf_py {
namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;

// Shape [..., dof] and finite, else ShapeError / DomainError (both ValueError in Python).
void check_q(const liesvf::Robot& robot, const Array& q) {
  if (q.ndim() < 1 || q.shape(q.ndim() - 1) != robot.dof()) {
    std::string shape = "(";
    for (py::ssize_t i = 0; i < q.ndim(); ++i) shape += (i ? ", " : "") + std::to_string(q.shape(i));
    shape += q.ndim() == 1 ? ",)" : ")";
    throw liesvf::ShapeError("Robot: q must have shape (..., " + std::to_string(robot.dof()) + "), got " + shape);
  }
  const double* d = q.data();
  for (py::ssize_t i = 0; i < q.size(); ++i) {
    if (!std::isfinite(d[i])) throw liesvf::DomainError("Robot: q is not finite");
  }
}

std::vector<py::ssize_t> batch_shape(const Array& q, py::ssize_t rows, py::ssize_t cols) {
  std::vector<py::ssize_t> shape(q.shape(), q.shape() + q.ndim() - 1);
  shape.push_back(rows);
  shape.push_back(cols);
  return shape;
}

// Evaluate per configuration with a Kinematics workspace; out is C-ordered [..., rows, cols].
template <bool kJacobian>
Array evaluate(const liesvf::Robot& robot, const Array& q) {
  check_q(robot, q);
  const int n = robot.dof();
  const py::ssize_t rows = kJacobian ? 6 : 4, cols = kJacobian ? n : 4;
  Array out(batch_shape(q, rows, cols));
  py::ssize_t count = 1;  // number of configurations (not q.size() / n, which fails for dof = 0)
  for (py::ssize_t i = 0; i + 1 < q.ndim(); ++i) count *= q.shape(i);
  liesvf::Kinematics kin(robot);
  Eigen::Matrix4d pose;
  Eigen::Matrix<double, 6, Eigen::Dynamic> jac(6, n);
  double* o = out.mutable_data();
  for (py::ssize_t b = 0; b < count; ++b) {
    const Eigen::Map<const Eigen::VectorXd> qb(q.data() + b * n, n);
    if (kJacobian) {
      kin.fk_and_jacobian(qb, pose, jac);
      Eigen::Map<Eigen::Matrix<double, 6, Eigen::Dynamic, Eigen::RowMajor>>(o + b * 6 * n, 6, n) = jac;
    } else {
      kin.fk(qb, pose);
      Eigen::Map<Eigen::Matrix<double, 4, 4, Eigen::RowMajor>>(o + b * 16) = pose;
    }
  }
  return out;
}

std::string fspath(const py::object& path) {
  return py::module_::import("os").attr("fsdecode")(path).cast<std::string>();
}

}  // namespace

void bind_robot(py::module_& m) {
  py::class_<liesvf::JointLimits>(m, "JointLimits",
                                  "Joint limits (rad, m, rad/s, m/s), one entry per movable joint. Continuous "
                                  "joints: lower = -inf, upper = +inf; no velocity limit: +inf.")
      .def_property_readonly("lower", [](const liesvf::JointLimits& l) { return Eigen::VectorXd(l.lower); })
      .def_property_readonly("upper", [](const liesvf::JointLimits& l) { return Eigen::VectorXd(l.upper); })
      .def_property_readonly("velocity", [](const liesvf::JointLimits& l) { return Eigen::VectorXd(l.velocity); })
      .def("__repr__", [](const liesvf::JointLimits& l) {
        return "JointLimits(dof=" + std::to_string(l.lower.size()) + ")";
      });

  py::class_<liesvf::Robot>(m, "Robot",
                            "A serial chain from a URDF between a base and a tip link. fk(q): tip pose in the base "
                            "frame (4x4); jacobian(q): 6 x dof [v; w] of the tip origin, base frame (KDL "
                            "convention). q: [..., dof] float64, finite. See docs/conventions.md.")
      .def_static(
          "from_urdf",
          [](const py::object& path, const std::string& base, const std::string& tip) {
            return liesvf::Robot::from_urdf_file(fspath(path), base, tip);
          },
          py::arg("path"), py::arg("base"), py::arg("tip"),
          "Load the chain base -> tip from a URDF file. OSError if unreadable, ValueError if invalid.")
      .def_static("from_urdf_string", &liesvf::Robot::from_urdf_string, py::arg("xml"), py::arg("base"),
                  py::arg("tip"), "Load the chain base -> tip from URDF XML text. ValueError if invalid.")
      .def_property_readonly("dof", &liesvf::Robot::dof)
      .def_property_readonly("joint_names", &liesvf::Robot::joint_names)
      .def_property_readonly("base_link", &liesvf::Robot::base_link)
      .def_property_readonly("tip_link", &liesvf::Robot::tip_link)
      .def_property_readonly("joint_limits", [](const liesvf::Robot& r) { return r.limits(); })
      .def("fk", &evaluate<false>, py::arg("q"), "Tip pose in the base frame: [..., dof] -> [..., 4, 4].")
      .def("jacobian", &evaluate<true>, py::arg("q"),
           "Geometric Jacobian [v; w] of the tip origin in the base frame: [..., dof] -> [..., 6, dof].")
      .def("__repr__", [](const liesvf::Robot& r) {
        return "Robot(base='" + r.base_link() + "', tip='" + r.tip_link() + "', dof=" + std::to_string(r.dof()) +
               ")";
      });
}

}  // namespace liesvf_py
