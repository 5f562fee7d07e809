#pragma once
// Moved to liesvf/control/robot.hpp (the control layer); this path keeps working.
#include "liesvf/control/robot.hpp"
