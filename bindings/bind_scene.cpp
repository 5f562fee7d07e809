// liesvf.Scene: obstacles in the world frame and the exact signed distance to the nearest one
// (cpp/include/liesvf/scene/scene.hpp). Points are float64 (3,) or, batched, (*, 3). Errors: a wrong shape ->
// ShapeError, NaN / inf -> DomainError (both ValueError; a batch names the point), a bad file -> FormatError /
// DomainError / ModelError (ValueError) naming the entry, an unreadable file -> IoError (OSError).
// eigen.h: the obstacle parameters go out as numpy arrays through its casters (as in the other bindings)
#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>
#include <pybind11/stl.h>

#include <cmath>
#include <sstream>
#include <string>
#include <vector>

#include "bindings.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/scene/scene.hpp"

namespace py = pybind11;
using liesvf::Scene;

namespace liesvf_py {
namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Shape = std::vector<py::ssize_t>;

std::string shape_str(const Array& a) {
  std::string out = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) out += (i ? ", " : "") + std::to_string(a.shape(i));
  return out + (a.ndim() == 1 ? ",)" : ")");
}

// A batch of points (*, 3): the array, its leading shape and the number of points; every point finite.
struct Points {
  Array a;
  Shape lead;
  py::ssize_t n = 1;
};

Points as_points(const py::handle& obj, bool single) {
  Points p{Array::ensure(obj), {}, 1};
  if (!p.a) throw liesvf::ShapeError("Scene: the point is not convertible to a float64 array");
  const py::ssize_t nd = p.a.ndim();
  if (single ? (nd != 1 || p.a.shape(0) != 3) : (nd < 1 || p.a.shape(nd - 1) != 3)) {
    const char* want = single ? "a point of shape (3,)" : "points of shape (*, 3)";
    throw liesvf::ShapeError(std::string("Scene: expected ") + want + ", got shape " + shape_str(p.a));
  }
  for (py::ssize_t i = 0; i + 1 < nd; ++i) {
    p.lead.push_back(p.a.shape(i));
    p.n *= p.a.shape(i);
  }
  const double* d = p.a.data();
  for (py::ssize_t i = 0; i < p.n; ++i) {
    if (!(std::isfinite(d[3 * i]) && std::isfinite(d[3 * i + 1]) && std::isfinite(d[3 * i + 2]))) {
      if (p.lead.empty()) throw liesvf::DomainError("Scene: the point is not finite");
      throw liesvf::DomainError("Scene: point " + std::to_string(i) + " of the batch is not finite");
    }
  }
  return p;
}

Eigen::Vector3d point_at(const Points& p, py::ssize_t i) {
  const double* d = p.a.data() + 3 * i;
  return Eigen::Vector3d(d[0], d[1], d[2]);
}

// distances (*) and, if wanted, gradients (*, 3) of a batch, without the GIL (the arrays are kept alive here).
py::object batch(const Scene& s, const py::handle& P, bool with_gradients) {
  const Points p = as_points(P, false);
  Array d(p.lead);
  Shape gshape = p.lead;
  gshape.push_back(3);
  Array g(with_gradients ? gshape : Shape{0, 3});
  double* dd = d.mutable_data();
  double* gg = g.mutable_data();
  {
    py::gil_scoped_release release;
    Eigen::Vector3d grad;
    for (py::ssize_t i = 0; i < p.n; ++i) {
      dd[i] = s.distance(point_at(p, i), grad);
      if (with_gradients) Eigen::Map<Eigen::Vector3d>(gg + 3 * i) = grad;
    }
  }
  if (with_gradients) return py::make_tuple(d, g);
  return std::move(d);
}

// One obstacle as a dict: "type" and its parameters (canonical: a plane's normal unit; a box's rotation 3x3, its
// columns the box axes in the world frame).
py::dict obstacle_dict(const liesvf::Obstacle& o) {
  py::dict out;
  out["type"] = liesvf::obstacle_type_name(o);
  if (const auto* s = std::get_if<liesvf::Sphere>(&o)) {
    out["center"] = s->center;
    out["radius"] = s->radius;
  } else if (const auto* b = std::get_if<liesvf::Box>(&o)) {
    out["center"] = b->center;
    out["half_extents"] = b->half_extents;
    out["rotation"] = b->rotation;
  } else if (const auto* c = std::get_if<liesvf::Capsule>(&o)) {
    out["a"] = c->a;
    out["b"] = c->b;
    out["radius"] = c->radius;
  } else if (const auto* y = std::get_if<liesvf::Cylinder>(&o)) {
    out["a"] = y->a;
    out["b"] = y->b;
    out["radius"] = y->radius;
  } else if (const auto* p = std::get_if<liesvf::Plane>(&o)) {
    out["point"] = p->point;
    out["normal"] = p->normal;
  }
  return out;
}

std::string fspath(const py::object& path) {
  return py::module_::import("os").attr("fsdecode")(path).cast<std::string>();
}

}  // namespace

void bind_scene(py::module_& m) {
  py::class_<Scene>(m, "Scene",
                    "Obstacles in the world frame (sphere, box, capsule, cylinder, plane = half-space) and a margin. "
                    "distance(p): the exact signed distance (m) from p to the nearest obstacle's surface, negative "
                    "inside, +inf for no obstacle; the margin (metres the scene's users keep free) is not "
                    "subtracted. The gradient is a unit vector (the nearest obstacle's outward direction). See "
                    "cpp/include/liesvf/scene/scene.hpp and primitives.hpp.")
      .def_static(
          "load", [](const py::object& path) { return Scene::from_yaml_file(fspath(path)); }, py::arg("path"),
          "A scene from a YAML file ({obstacles: [{type: sphere, center: [x, y, z], radius: r}, ...], margin: m}). "
          "OSError if unreadable, ValueError naming the entry if invalid.")
      .def_static("from_yaml", &Scene::from_yaml_string, py::arg("text"),
                  "A scene from YAML text (the format of load). ValueError naming the entry if invalid.")
      .def_static(
          "from_urdf",
          [](const py::object& path, double margin) { return Scene::from_urdf_file(fspath(path), margin); },
          py::arg("path"), py::arg("margin") = 0.0,
          "The <collision> boxes, spheres and cylinders of a URDF in its root link's frame (every joint at zero). "
          "A mesh collision is a ModelError naming the link.")
      .def_static("from_urdf_string", &Scene::from_urdf_string, py::arg("xml"), py::arg("margin") = 0.0,
                  "As from_urdf, from the XML text.")
      .def_property_readonly("margin", &Scene::margin, "Metres kept free around every obstacle (>= 0).")
      .def("__len__", &Scene::size)
      .def(
          "distance",
          [](const Scene& s, const py::handle& p) { return s.distance(point_at(as_points(p, true), 0)); },
          py::arg("p"), "The signed distance (float) from the point p (3,) to the nearest obstacle.")
      .def(
          "distance_and_gradient",
          [](const Scene& s, const py::handle& p) {
            Eigen::Vector3d g;
            const double d = s.distance(point_at(as_points(p, true), 0), g);
            return py::make_tuple(d, Eigen::VectorXd(g));
          },
          py::arg("p"), "(distance, gradient (3,)) at the point p (3,).")
      .def(
          "distances", [](const Scene& s, const py::handle& P) { return batch(s, P, false); }, py::arg("P"),
          "Signed distances (*) of the points P (*, 3).")
      .def(
          "distances_and_gradients", [](const Scene& s, const py::handle& P) { return batch(s, P, true); },
          py::arg("P"), "(distances (*), gradients (*, 3)) of the points P (*, 3).")
      .def(
          "obstacles",
          [](const Scene& s) {
            py::list out;
            for (const liesvf::Obstacle& o : s.obstacles()) out.append(obstacle_dict(o));
            return out;
          },
          "The obstacles as dicts, in order: {'type': 'sphere', 'center', 'radius'}, {'type': 'box', 'center', "
          "'half_extents', 'rotation' (3x3, its columns the box axes)}, {'type': 'capsule' or 'cylinder', 'a', 'b', "
          "'radius'}, {'type': 'plane', 'point', 'normal' (unit; the obstacle is the side it points away from)}.")
      .def("__repr__", [](const Scene& s) {
        std::ostringstream os;
        os << "Scene(obstacles=" << s.size() << ", margin=" << s.margin() << ")";
        return os.str();
      });
}

}  // namespace liesvf_py
