#pragma once
// Moved to liesvf/control/controller.hpp (the control layer); this path keeps working.
#include "liesvf/control/controller.hpp"
