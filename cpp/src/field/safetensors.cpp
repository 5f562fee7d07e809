// Strict safetensors reader: see cpp/include/liesvf/field/safetensors.hpp.
#include "liesvf/field/safetensors.hpp"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <utility>

#include "liesvf/errors.hpp"

namespace liesvf {
namespace {

using nlohmann::json;

[[noreturn]] void fail(const std::string& what) { throw FormatError("safetensors: " + what); }

std::uint64_t read_le_u64(const std::uint8_t* p) {
  std::uint64_t v = 0;
  for (int i = 7; i >= 0; --i) v = (v << 8) | p[i];
  return v;
}

// Little-endian decoding independent of the host byte order.
double read_le_f64(const std::uint8_t* p) {
  const std::uint64_t bits = read_le_u64(p);
  double v;
  std::memcpy(&v, &bits, sizeof v);
  return v;
}

double read_le_f32(const std::uint8_t* p) {
  const std::uint32_t bits = static_cast<std::uint32_t>(p[0]) | (static_cast<std::uint32_t>(p[1]) << 8) |
                             (static_cast<std::uint32_t>(p[2]) << 16) | (static_cast<std::uint32_t>(p[3]) << 24);
  float v;
  std::memcpy(&v, &bits, sizeof v);
  return static_cast<double>(v);
}

// Our headers nest three levels deep; refusing deeper nesting before parsing keeps the DOM (and its recursive
// destruction) small whatever the input.
constexpr int kMaxDepth = 8;

void check_nesting(const char* s, std::size_t n) {
  int depth = 0;
  bool in_string = false;
  for (std::size_t i = 0; i < n; ++i) {
    const char c = s[i];
    if (in_string) {
      if (c == '\\') {
        ++i;  // skip the escaped character (a stray backslash at the end is left to the parser)
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '{' || c == '[') {
      if (++depth > kMaxDepth) fail("JSON header nested deeper than " + std::to_string(kMaxDepth));
    } else if (c == '}' || c == ']') {
      --depth;
    }
  }
}

bool known_other_dtype(const std::string& d) {
  static const char* const names[] = {"BOOL", "U8",  "I8",  "I16", "U16", "F16",     "BF16",    "I32",
                                      "U32",  "I64", "U64", "F8_E5M2", "F8_E4M3", "F8_E8M0", "F4", "F6_E2M3",
                                      "F6_E3M2", "C64"};
  return std::any_of(std::begin(names), std::end(names), [&](const char* n) { return d == n; });
}

std::uint64_t as_u64(const json& v, const std::string& what) {
  // Floats ("1.0"), negatives and numbers beyond uint64 (which nlohmann stores as float) are all refused.
  if (v.is_number_unsigned()) return v.get<std::uint64_t>();
  if (v.is_number_integer()) fail(what + " is negative");
  fail(what + " is not a non-negative integer");
}

struct Entry {
  std::string name;
  Tensor::DType dtype;
  std::vector<std::int64_t> shape;
  std::uint64_t begin, end;
};

Entry parse_entry(const std::string& name, const json& info, std::uint64_t buffer_size) {
  if (!info.is_object()) fail("entry '" + name + "' is not an object");
  for (auto it = info.begin(); it != info.end(); ++it) {
    if (it.key() != "dtype" && it.key() != "shape" && it.key() != "data_offsets")
      fail("entry '" + name + "' has an unknown field '" + it.key() + "'");
  }
  const auto dt = info.find("dtype"), sh = info.find("shape"), off = info.find("data_offsets");
  if (dt == info.end() || sh == info.end() || off == info.end())
    fail("entry '" + name + "' needs dtype, shape and data_offsets");

  Entry e;
  e.name = name;
  if (!dt->is_string()) fail("entry '" + name + "': dtype is not a string");
  const std::string& dtype = dt->get_ref<const std::string&>();
  std::uint64_t elem = 0;
  if (dtype == "F64") {
    e.dtype = Tensor::DType::F64;
    elem = 8;
  } else if (dtype == "F32") {
    e.dtype = Tensor::DType::F32;
    elem = 4;
  } else if (known_other_dtype(dtype)) {
    fail("entry '" + name + "': dtype " + dtype + " is not supported (F64 or F32 only)");
  } else {
    fail("entry '" + name + "': unknown dtype '" + dtype + "'");
  }

  if (!sh->is_array()) fail("entry '" + name + "': shape is not an array");
  // numel * elem must equal the byte range, which is at most the buffer: bound the product as we go so it can
  // never overflow.
  const std::uint64_t max_numel = buffer_size / elem;
  std::uint64_t numel = 1;
  bool zero = false;
  e.shape.reserve(sh->size());
  for (const json& dim : *sh) {
    const std::uint64_t n = as_u64(dim, "entry '" + name + "': a shape dimension");
    if (n > static_cast<std::uint64_t>(std::numeric_limits<std::int64_t>::max()))
      fail("entry '" + name + "': shape dimension too large");
    e.shape.push_back(static_cast<std::int64_t>(n));
    if (n == 0) zero = true;
    if (!zero) {
      if (n > max_numel || numel > max_numel / n) fail("entry '" + name + "': shape larger than the data buffer");
      numel *= n;
    }
  }
  if (zero) numel = 0;

  if (!off->is_array() || off->size() != 2) fail("entry '" + name + "': data_offsets is not [begin, end]");
  e.begin = as_u64((*off)[0], "entry '" + name + "': data_offsets[0]");
  e.end = as_u64((*off)[1], "entry '" + name + "': data_offsets[1]");
  if (e.begin > e.end) fail("entry '" + name + "': data_offsets begin > end");
  if (e.end > buffer_size) fail("entry '" + name + "': data_offsets past the end of the buffer");
  if (numel * elem != e.end - e.begin)
    fail("entry '" + name + "': shape and dtype need " + std::to_string(numel * elem) + " bytes, data_offsets give " +
         std::to_string(e.end - e.begin));
  return e;
}

}  // namespace

SafeTensors SafeTensors::from_bytes(std::string_view bytes) {
  return from_bytes(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size());
}

SafeTensors SafeTensors::from_bytes(const std::uint8_t* data, std::size_t size) {
  if (size < 8 || data == nullptr) fail("file shorter than the 8-byte header length");
  const std::uint64_t n = read_le_u64(data);
  if (n > kSafetensorsMaxHeader) fail("header length " + std::to_string(n) + " exceeds the 100 MB limit");
  if (n > size - 8) fail("header length " + std::to_string(n) + " exceeds the file size");
  const char* header = reinterpret_cast<const char*>(data + 8);
  const std::uint8_t* buffer = data + 8 + n;
  const std::uint64_t buffer_size = size - 8 - n;

  check_nesting(header, static_cast<std::size_t>(n));
  json j;
  try {
    j = json::parse(header, header + n, /*cb=*/nullptr, /*allow_exceptions=*/false);
  } catch (const json::exception& e) {
    fail(std::string("JSON header: ") + e.what());
  }
  if (j.is_discarded()) fail("JSON header does not parse");
  if (!j.is_object()) fail("JSON header is not an object");

  SafeTensors out;
  std::vector<Entry> entries;
  entries.reserve(j.size());
  for (auto it = j.begin(); it != j.end(); ++it) {
    if (it.key() == "__metadata__") {
      if (!it->is_object()) fail("__metadata__ is not an object");
      for (auto m = it->begin(); m != it->end(); ++m) {
        if (!m->is_string()) fail("__metadata__ value of '" + m.key() + "' is not a string");
        out.metadata_.emplace(m.key(), m->get<std::string>());
      }
      continue;
    }
    entries.push_back(parse_entry(it.key(), *it, buffer_size));
  }

  // The byte ranges must tile the buffer exactly: no gap, no overlap, nothing left over.
  std::vector<const Entry*> order;
  order.reserve(entries.size());
  for (const Entry& e : entries) order.push_back(&e);
  std::sort(order.begin(), order.end(), [](const Entry* a, const Entry* b) {
    return a->begin != b->begin ? a->begin < b->begin : a->end < b->end;
  });
  std::uint64_t expected = 0;
  for (const Entry* e : order) {
    if (e->begin < expected) fail("tensor '" + e->name + "' overlaps another tensor");
    if (e->begin > expected) fail("gap in the data buffer before tensor '" + e->name + "'");
    expected = e->end;
  }
  if (expected != buffer_size)
    fail("data buffer has " + std::to_string(buffer_size - expected) + " bytes not covered by any tensor");

  for (const Entry& e : entries) {
    Tensor t;
    t.dtype = e.dtype;
    t.shape = e.shape;
    const std::uint64_t elem = e.dtype == Tensor::DType::F64 ? 8 : 4;
    const std::size_t numel = static_cast<std::size_t>((e.end - e.begin) / elem);
    t.data.resize(numel);
    const std::uint8_t* p = buffer + e.begin;
    if (e.dtype == Tensor::DType::F64) {
      for (std::size_t i = 0; i < numel; ++i) t.data[i] = read_le_f64(p + 8 * i);
    } else {
      for (std::size_t i = 0; i < numel; ++i) t.data[i] = read_le_f32(p + 4 * i);
    }
    out.tensors_.emplace(e.name, std::move(t));
  }
  return out;
}

SafeTensors SafeTensors::load(const std::string& path) {
  // Check for a regular file first: a directory "opens" as a stream and reports a meaningless size.
  std::error_code ec;
  const auto status = std::filesystem::status(path, ec);
  if (ec || !std::filesystem::exists(status)) throw IoError("safetensors: cannot open '" + path + "' (no such file)");
  if (!std::filesystem::is_regular_file(status)) throw IoError("safetensors: '" + path + "' is not a regular file");
  const std::uintmax_t size = std::filesystem::file_size(path, ec);
  if (ec) throw IoError("safetensors: cannot read the size of '" + path + "'");
  std::ifstream f(path, std::ios::binary);
  if (!f) throw IoError("safetensors: cannot open '" + path + "'");
  std::string bytes(static_cast<std::size_t>(size), '\0');
  if (size > 0 && !f.read(bytes.data(), static_cast<std::streamsize>(size)))
    throw IoError("safetensors: cannot read '" + path + "'");
  try {
    return from_bytes(bytes);
  } catch (const FormatError& e) {
    throw FormatError(std::string(e.what()) + " (in '" + path + "')");
  }
}

const Tensor& SafeTensors::at(const std::string& name) const {
  const auto it = tensors_.find(name);
  if (it == tensors_.end()) throw ModelError("safetensors: no tensor named '" + name + "'");
  return it->second;
}

}  // namespace liesvf
