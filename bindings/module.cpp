// liesvf._core: the C++ library seen from Python. Exceptions map onto Python's: liesvf errors that are about
// values (format, shape, domain, model) subclass ValueError, IoError subclasses OSError.
#include <pybind11/pybind11.h>

#include "bindings.hpp"
#include "liesvf/errors.hpp"

namespace py = pybind11;

PYBIND11_MODULE(_core, m) {
  m.doc() = "liesvf C++ core (Lie groups, scenes, stable vector fields, robot, controller)";
  m.attr("__version__") = LIESVF_VERSION;

  static py::exception<liesvf::Error> error(m, "Error", PyExc_Exception);
  static py::exception<liesvf::IoError> io_error(m, "IoError", PyExc_OSError);
  static py::exception<liesvf::FormatError> format_error(m, "FormatError", PyExc_ValueError);
  static py::exception<liesvf::ShapeError> shape_error(m, "ShapeError", PyExc_ValueError);
  static py::exception<liesvf::DomainError> domain_error(m, "DomainError", PyExc_ValueError);
  static py::exception<liesvf::ModelError> model_error(m, "ModelError", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const liesvf::IoError& e) {
      PyErr_SetString(io_error.ptr(), e.what());
    } catch (const liesvf::FormatError& e) {
      PyErr_SetString(format_error.ptr(), e.what());
    } catch (const liesvf::ShapeError& e) {
      PyErr_SetString(shape_error.ptr(), e.what());
    } catch (const liesvf::DomainError& e) {
      PyErr_SetString(domain_error.ptr(), e.what());
    } catch (const liesvf::ModelError& e) {
      PyErr_SetString(model_error.ptr(), e.what());
    } catch (const liesvf::Error& e) {
      PyErr_SetString(error.ptr(), e.what());
    }
  });

  liesvf_py::bind_lie(m);
  liesvf_py::bind_scene(m);
  liesvf_py::bind_field(m);
  liesvf_py::bind_modulated_field(m);
  liesvf_py::bind_robot(m);
  liesvf_py::bind_controller(m);
}
