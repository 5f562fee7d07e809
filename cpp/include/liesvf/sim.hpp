#pragma once
// Moved to liesvf/control/sim.hpp (the control layer); this path keeps working.
#include "liesvf/control/sim.hpp"
