// The test safetensors writer (safetensors_writer.hpp), compiled once into liesvf_test_support.
#include "safetensors_writer.hpp"

#include <cstring>
#include <nlohmann/json.hpp>

namespace liesvf_test {

std::string le_bytes_f64(const std::vector<double>& v) {
  std::string out(v.size() * 8, '\0');
  for (std::size_t i = 0; i < v.size(); ++i) {
    std::uint64_t bits;
    std::memcpy(&bits, &v[i], 8);
    for (int b = 0; b < 8; ++b) out[8 * i + b] = static_cast<char>((bits >> (8 * b)) & 0xff);
  }
  return out;
}

std::string le_bytes_f32(const std::vector<float>& v) {
  std::string out(v.size() * 4, '\0');
  for (std::size_t i = 0; i < v.size(); ++i) {
    std::uint32_t bits;
    std::memcpy(&bits, &v[i], 4);
    for (int b = 0; b < 4; ++b) out[4 * i + b] = static_cast<char>((bits >> (8 * b)) & 0xff);
  }
  return out;
}

RawTensor f64(std::vector<std::int64_t> shape, const std::vector<double>& values) {
  return RawTensor{"F64", std::move(shape), le_bytes_f64(values)};
}

std::string frame(const std::string& header, const std::string& buffer) {
  std::string out(8, '\0');
  const std::uint64_t n = header.size();
  for (int b = 0; b < 8; ++b) out[b] = static_cast<char>((n >> (8 * b)) & 0xff);
  return out + header + buffer;
}

std::string encode(const std::map<std::string, RawTensor>& tensors,
                   const std::map<std::string, std::string>& metadata) {
  nlohmann::json header = nlohmann::json::object();
  std::string buffer;
  for (const auto& [name, t] : tensors) {
    const std::size_t begin = buffer.size();
    buffer += t.bytes;
    header[name] = {{"dtype", t.dtype}, {"shape", t.shape}, {"data_offsets", {begin, buffer.size()}}};
  }
  if (!metadata.empty()) header["__metadata__"] = metadata;
  return frame(header.dump(), buffer);
}

}  // namespace liesvf_test
