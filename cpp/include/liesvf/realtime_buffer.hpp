#pragma once
// Moved to liesvf/control/realtime_buffer.hpp (the control layer); this path keeps working.
#include "liesvf/control/realtime_buffer.hpp"
