#pragma once
// Moved to liesvf/field/analytic_field.hpp (the field layer); this path keeps working.
#include "liesvf/field/analytic_field.hpp"
