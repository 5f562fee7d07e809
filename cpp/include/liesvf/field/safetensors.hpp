#pragma once
// A small, strict reader of the safetensors format (https://github.com/huggingface/safetensors), enough for the
// weight files of docs/conventions.md ("Weight files"): F64 and F32 tensors (F32 is widened to double), plus the
// string-to-string "__metadata__" map.
//
// File layout: an 8-byte little-endian header length N, N bytes of a JSON object
// {name: {"dtype": "F64", "shape": [..], "data_offsets": [begin, end]}, "__metadata__": {str: str}}, then the
// byte buffer; offsets are relative to the buffer. Everything is validated: the tensors' byte ranges must match
// their shapes, lie inside the buffer, not overlap, and cover it exactly (as the reference implementation
// requires). Corrupt input never crashes or hangs: it throws FormatError (IoError when the file cannot be read at
// all). Memory stays proportional to the input: the file, plus the parsed JSON (~10x the header at worst; the
// header is capped at 100 MB and its nesting at 8 levels).
#include <cstddef>
#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

namespace liesvf {

/// One tensor, row-major (C order) as stored, converted to double.
struct Tensor {
  enum class DType { F64, F32 };
  DType dtype = DType::F64;            ///< the dtype in the file (the data is double either way)
  std::vector<std::int64_t> shape;     ///< may be empty (a scalar: one element)
  std::vector<double> data;            ///< product(shape) values, row-major

  std::int64_t numel() const { return static_cast<std::int64_t>(data.size()); }
};

/// Sanity limit on the JSON header (as in the reference implementation): larger headers are FormatError.
constexpr std::uint64_t kSafetensorsMaxHeader = 100ull * 1000 * 1000;

class SafeTensors {
 public:
  /// Reads and validates a file. Throws IoError (missing / unreadable), FormatError (anything malformed).
  static SafeTensors load(const std::string& path);
  /// Parses and validates an in-memory file. Throws FormatError.
  static SafeTensors from_bytes(const std::uint8_t* data, std::size_t size);
  static SafeTensors from_bytes(std::string_view bytes);

  const std::map<std::string, Tensor>& tensors() const { return tensors_; }
  const std::map<std::string, std::string>& metadata() const { return metadata_; }
  bool contains(const std::string& name) const { return tensors_.count(name) != 0; }
  /// The tensor called name; throws ModelError if absent (the file is well-formed, the model incomplete).
  const Tensor& at(const std::string& name) const;

 private:
  std::map<std::string, Tensor> tensors_;
  std::map<std::string, std::string> metadata_;
};

}  // namespace liesvf
