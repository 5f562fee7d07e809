// libFuzzer harness for the field-file loader (build: -DLIESVF_FUZZ=ON with clang, see CMakeLists.txt).
// Any input must either load or throw FormatError / ModelError: another exception, a crash, a sanitizer report,
// a hang or runaway memory is a bug. Whatever loads must also evaluate at its own target without throwing.
//   build/fuzz/fuzz_safetensors -dict=tests/fuzz/safetensors.dict build/fuzz/corpus tests/fuzz/corpus
#include <cstddef>
#include <cstdint>

#include "liesvf/errors.hpp"
#include "liesvf/field/safetensors.hpp"
#include "liesvf/field/vector_field.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const liesvf::SafeTensors st = liesvf::SafeTensors::from_bytes(data, size);
    (void)st;
  } catch (const liesvf::FormatError&) {
  }
  try {
    const liesvf::VectorField f = liesvf::VectorField::from_bytes(data, size);
    liesvf::VectorField::Workspace ws(f);
    const liesvf::VectorField::Vector v = f.velocity(ws, f.target());
    liesvf::VectorField::Vector out;
    if (!f.try_velocity(ws, f.target(), f.target(), out)) __builtin_trap();  // a valid target must evaluate
    (void)v;
  } catch (const liesvf::FormatError&) {
  } catch (const liesvf::ModelError&) {
  }
  return 0;
}
