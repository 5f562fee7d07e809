#pragma once
// Moved to liesvf/control/rate_loop.hpp (the control layer); this path keeps working.
#include "liesvf/control/rate_loop.hpp"
