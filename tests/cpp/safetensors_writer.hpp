#pragma once
// Test helper: a tiny safetensors writer (independent of the library's reader) used to build valid and
// deliberately corrupt files in memory. Layout: 8-byte LE header length, JSON header, byte buffer.
// Compiled once, in safetensors_writer.cpp (the liesvf_test_support library).
#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace liesvf_test {

struct RawTensor {
  std::string dtype = "F64";
  std::vector<std::int64_t> shape;
  std::string bytes;  // little-endian payload
};

std::string le_bytes_f64(const std::vector<double>& v);

std::string le_bytes_f32(const std::vector<float>& v);

RawTensor f64(std::vector<std::int64_t> shape, const std::vector<double>& values);

/// Prefix a JSON header (given as text, so tests can write malformed ones) with its length, append the buffer.
std::string frame(const std::string& header, const std::string& buffer);

/// A well-formed file: tensors laid out back to back in name order.
std::string encode(const std::map<std::string, RawTensor>& tensors,
                   const std::map<std::string, std::string>& metadata);

}  // namespace liesvf_test
