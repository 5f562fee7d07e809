#pragma once
// Moved to liesvf/field/safetensors.hpp (the field layer); this path keeps working.
#include "liesvf/field/safetensors.hpp"
