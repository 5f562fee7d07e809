#pragma once
// Moved to liesvf/field/ (the field layer): VectorField in vector_field.hpp, its controller adapters in
// task_adapters.hpp. This path keeps working.
#include "liesvf/field/task_adapters.hpp"
#include "liesvf/field/vector_field.hpp"
