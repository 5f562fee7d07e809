#pragma once
// One bind_* function per part of the C++ library; module.cpp calls them all.
#include <pybind11/pybind11.h>

#include <memory>

#include "liesvf/field/task_field.hpp"

namespace liesvf_py {
using TaskSpaceFieldClass = pybind11::class_<liesvf::TaskSpaceField, std::shared_ptr<liesvf::TaskSpaceField>>;
/// The TaskSpaceField base class (twist, default_target), defined once; bind_field adds its VectorField
/// constructor, bind_controller its subclasses.
TaskSpaceFieldClass bind_task_space_field(pybind11::module_& m);
void bind_lie(pybind11::module_& m);
void bind_scene(pybind11::module_& m);
void bind_field(pybind11::module_& m);
void bind_modulated_field(pybind11::module_& m);
void bind_robot(pybind11::module_& m);
void bind_controller(pybind11::module_& m);
}  // namespace liesvf_py
