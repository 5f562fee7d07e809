// Reading a whole text file that a user names, refusing what is not a regular file (text_file.hpp).
#include "text_file.hpp"

#include <filesystem>
#include <fstream>
#include <sstream>

#include "liesvf/errors.hpp"

namespace liesvf {
namespace detail {

std::string read_text_file(const std::string& path, const std::string& what, std::uintmax_t max_bytes) {
  // std::filesystem would stop at the NUL and open the file named by the prefix.
  if (path.find('\0') != std::string::npos) throw IoError(what + ": the path contains a NUL character");
  const std::string where = what + " '" + path + "': ";
  std::error_code ec;
  const std::filesystem::file_status status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) throw IoError(where + "no such file");
  // checked before opening: opening a FIFO for reading blocks until a writer appears
  if (!std::filesystem::is_regular_file(status)) throw IoError(where + "not a regular file");
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) throw IoError(where + "cannot read its size");
  if (size > max_bytes) throw IoError(where + "larger than " + std::to_string(max_bytes) + " bytes");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw IoError(where + "cannot open file");
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw IoError(where + "read error");
  return text.str();
}

}  // namespace detail
}  // namespace liesvf
