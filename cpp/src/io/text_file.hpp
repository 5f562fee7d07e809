#pragma once
// Reading a whole text file that a user names (a scene's YAML or URDF), refusing what is not a regular file.
#include <cstdint>
#include <string>

namespace liesvf {
namespace detail {

/// The bytes of the regular file `path`. IoError ("<what> '<path>': ...") if the path holds a NUL, names nothing,
/// is not a regular file (a directory, a FIFO, which would block the open, or a device like /dev/zero, which never
/// ends), is larger than max_bytes, or cannot be read.
std::string read_text_file(const std::string& path, const std::string& what,
                           std::uintmax_t max_bytes = std::uintmax_t{64} << 20);

}  // namespace detail
}  // namespace liesvf
