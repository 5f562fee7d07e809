#pragma once
// Moved to liesvf/field/task_field.hpp (the field layer); this path keeps working.
#include "liesvf/field/task_field.hpp"
