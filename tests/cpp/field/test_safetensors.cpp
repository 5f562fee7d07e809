// The safetensors reader: a file written by the reference Python package, round trips through an independent
// test writer, and every kind of corruption -> FormatError (IoError for unreadable files), never a crash.
#include "liesvf/field/safetensors.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

#include "liesvf/errors.hpp"
#include "safetensors_writer.hpp"

using liesvf::FormatError;
using liesvf::IoError;
using liesvf::SafeTensors;
using liesvf::Tensor;
using liesvf_test::encode;
using liesvf_test::f64;
using liesvf_test::frame;
using liesvf_test::RawTensor;

namespace {

const std::string kTiny = std::string(LIESVF_TEST_DATA_DIR) + "/fields/tiny.safetensors";

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

// Header text for one F64 tensor "x" of the given shape and offsets.
std::string one_entry(const std::string& dtype, const std::string& shape, const std::string& offsets) {
  return R"({"x":{"dtype":")" + dtype + R"(","shape":)" + shape + R"(,"data_offsets":)" + offsets + "}}";
}

void expect_format_error(const std::string& bytes, const std::string& why) {
  EXPECT_THROW(SafeTensors::from_bytes(bytes), FormatError) << why;
}

}  // namespace

TEST(SafeTensors, ReadsTheReferenceWriter) {
  const SafeTensors st = SafeTensors::load(kTiny);
  ASSERT_EQ(st.tensors().size(), 4u);
  const Tensor& a = st.at("a");
  EXPECT_EQ(a.dtype, Tensor::DType::F64);
  ASSERT_EQ(a.shape, (std::vector<std::int64_t>{2, 3}));
  for (int i = 0; i < 6; ++i) EXPECT_EQ(a.data[i], i / 4.0);  // np.arange(6).reshape(2, 3) / 4, row-major
  const Tensor& b = st.at("b");
  EXPECT_EQ(b.dtype, Tensor::DType::F32);
  ASSERT_EQ(b.numel(), 3);
  EXPECT_EQ(b.data[0], 1.5);
  EXPECT_EQ(b.data[1], -2.25);
  EXPECT_EQ(b.data[2], static_cast<double>(0.1f));  // widened, not re-rounded
  const Tensor& s = st.at("scalar");
  EXPECT_TRUE(s.shape.empty());
  ASSERT_EQ(s.numel(), 1);
  EXPECT_EQ(s.data[0], 7.0);
  EXPECT_EQ(st.at("empty").numel(), 0);
  EXPECT_EQ(st.at("empty").shape, (std::vector<std::int64_t>{0, 3}));
  EXPECT_EQ(st.metadata().at("format"), "test");
  EXPECT_EQ(st.metadata().at("answer"), "42");
  EXPECT_THROW(st.at("nope"), liesvf::ModelError);
}

TEST(SafeTensors, RoundTripThroughTestWriter) {
  std::map<std::string, RawTensor> t;
  t["w"] = f64({3, 2}, {1, -2, 3.5, 1e-300, -0.0, 6});
  t["f"] = RawTensor{"F32", {2}, liesvf_test::le_bytes_f32({0.5f, -3.0f})};
  const SafeTensors st = SafeTensors::from_bytes(encode(t, {{"k", "v"}, {"empty", ""}}));
  EXPECT_EQ(st.at("w").data, (std::vector<double>{1, -2, 3.5, 1e-300, -0.0, 6}));
  EXPECT_TRUE(std::signbit(st.at("w").data[4]));
  EXPECT_EQ(st.at("f").data, (std::vector<double>{0.5, -3.0}));
  EXPECT_EQ(st.metadata().at("empty"), "");
  // No tensors at all and no metadata is a valid (empty) file.
  EXPECT_TRUE(SafeTensors::from_bytes(frame("{}", "")).tensors().empty());
  // Trailing spaces pad the header in the reference format.
  EXPECT_NO_THROW(SafeTensors::from_bytes(frame(one_entry("F64", "[1]", "[0,8]") + "    ", std::string(8, '\0'))));
}

TEST(SafeTensors, MissingOrUnreadableFileIsIoError) {
  EXPECT_THROW(SafeTensors::load("/nonexistent/dir/field.safetensors"), IoError);
  EXPECT_THROW(SafeTensors::load(std::filesystem::temp_directory_path().string()), IoError);  // a directory
}

TEST(SafeTensors, TruncationAtEveryLengthIsFormatError) {
  const std::string full = read_file(kTiny);
  ASSERT_GT(full.size(), 100u);
  ASSERT_NO_THROW(SafeTensors::from_bytes(full));
  for (std::size_t n = 0; n < full.size(); ++n)
    EXPECT_THROW(SafeTensors::from_bytes(full.substr(0, n)), FormatError) << "length " << n;
  // Extra bytes after the last tensor are not covered by any tensor.
  expect_format_error(full + "x", "trailing byte");
}

TEST(SafeTensors, RandomBitFlipsNeverCrash) {
  const std::string full = read_file(kTiny);
  std::mt19937 gen(7);
  int rejected = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    std::string b = full;
    const int flips = 1 + trial % 4;
    for (int k = 0; k < flips; ++k) {
      const std::size_t pos = std::uniform_int_distribution<std::size_t>(0, b.size() - 1)(gen);
      b[pos] = static_cast<char>(b[pos] ^ (1 << std::uniform_int_distribution<int>(0, 7)(gen)));
    }
    try {
      SafeTensors::from_bytes(b);
    } catch (const FormatError&) {
      ++rejected;
    }
    // Anything else (another exception type, a crash) fails the test.
  }
  EXPECT_GT(rejected, 0);
}

TEST(SafeTensors, BadHeaderLength) {
  const std::string good = read_file(kTiny);
  std::string b = good;
  b[0] = static_cast<char>(0xff);  // header length far beyond the file
  expect_format_error(b, "header too long for the file");
  std::string huge = good;
  huge[7] = static_cast<char>(0x7f);  // ~9e18
  expect_format_error(huge, "header length 2^62+");
  std::string big(8, '\0');
  const std::uint64_t n = liesvf::kSafetensorsMaxHeader + 1;
  for (int i = 0; i < 8; ++i) big[i] = static_cast<char>((n >> (8 * i)) & 0xff);
  expect_format_error(big, "over the 100 MB limit");
  expect_format_error(frame("", ""), "empty header");
}

TEST(SafeTensors, MalformedJson) {
  const std::string data(8, '\0');
  expect_format_error(frame("{", data), "unterminated");
  expect_format_error(frame("[1,2]", ""), "not an object");
  expect_format_error(frame("\"x\"", ""), "a string");
  expect_format_error(frame("{\"x\":\"\xff\xfe\"}", ""), "invalid UTF-8");
  expect_format_error(frame("{\"x\":1}", ""), "entry not an object");
  expect_format_error(frame(std::string(1000, '[') + std::string(1000, ']'), ""), "deep nesting");
  expect_format_error(frame("{\"a\":" + std::string(50, '{') + std::string(50, '}') + "}", ""), "deep objects");
  expect_format_error(frame(R"({"__metadata__":{"k":1}})", ""), "metadata value not a string");
  expect_format_error(frame(R"({"__metadata__":["k"]})", ""), "metadata not an object");
  expect_format_error(frame(R"({"x":{"dtype":"F64","shape":[1]}})", data), "missing data_offsets");
  expect_format_error(frame(R"({"x":{"dtype":"F64","data_offsets":[0,8]}})", data), "missing shape");
  expect_format_error(frame(R"({"x":{"shape":[1],"data_offsets":[0,8]}})", data), "missing dtype");
  expect_format_error(frame(R"({"x":{"dtype":"F64","shape":[1],"data_offsets":[0,8],"extra":0}})", data),
                      "unknown field");
}

TEST(SafeTensors, DtypeShapeAndOffsets) {
  const std::string d8(8, '\0'), d16(16, '\0');
  EXPECT_NO_THROW(SafeTensors::from_bytes(frame(one_entry("F64", "[2]", "[0,16]"), d16)));
  EXPECT_NO_THROW(SafeTensors::from_bytes(frame(one_entry("F32", "[4]", "[0,16]"), d16)));
  expect_format_error(frame(one_entry("I32", "[4]", "[0,16]"), d16), "integer dtype");
  expect_format_error(frame(one_entry("F16", "[8]", "[0,16]"), d16), "half");
  expect_format_error(frame(one_entry("f64", "[2]", "[0,16]"), d16), "lower-case dtype");
  expect_format_error(frame(R"({"x":{"dtype":64,"shape":[2],"data_offsets":[0,16]}})", d16), "dtype number");
  expect_format_error(frame(one_entry("F64", "[3]", "[0,16]"), d16), "shape needs 24 bytes");
  expect_format_error(frame(one_entry("F64", "[1]", "[0,16]"), d16), "shape needs 8 bytes");
  expect_format_error(frame(one_entry("F64", "[-2]", "[0,16]"), d16), "negative dimension");
  expect_format_error(frame(one_entry("F64", "[2.0]", "[0,16]"), d16), "float dimension");
  expect_format_error(frame(one_entry("F64", "[\"2\"]", "[0,16]"), d16), "string dimension");
  expect_format_error(frame(one_entry("F64", "2", "[0,16]"), d16), "shape not an array");
  expect_format_error(frame(one_entry("F64", "[4294967296,4294967296,4294967296]", "[0,16]"), d16), "overflow");
  expect_format_error(frame(one_entry("F64", "[18446744073709551616]", "[0,16]"), d16), "beyond uint64");
  expect_format_error(frame(one_entry("F64", "[2]", "[8,24]"), d16), "offsets past the end");
  expect_format_error(frame(one_entry("F64", "[2]", "[16,0]"), d16), "begin > end");
  expect_format_error(frame(one_entry("F64", "[2]", "[0]"), d16), "one offset");
  expect_format_error(frame(one_entry("F64", "[2]", "[0,16,24]"), d16), "three offsets");
  expect_format_error(frame(one_entry("F64", "[2]", "[-8,8]"), d16), "negative offset");
  expect_format_error(frame(one_entry("F64", "[1]", "[8,16]"), d16), "gap before");
  expect_format_error(frame(one_entry("F64", "[1]", "[0,8]"), d16), "bytes left over");
  expect_format_error(frame(R"({"x":{"dtype":"F64","shape":[2],"data_offsets":[0,16]},)"
                            R"("y":{"dtype":"F64","shape":[1],"data_offsets":[8,16]}})",
                            d16),
                      "overlap");
  expect_format_error(frame(R"({"x":{"dtype":"F64","shape":[1],"data_offsets":[0,8]},)"
                            R"("y":{"dtype":"F64","shape":[1],"data_offsets":[0,8]}})",
                            d8 + d8),
                      "two tensors on the same bytes");
  // Zero-element tensors take no bytes and may sit anywhere, even at the end.
  EXPECT_NO_THROW(SafeTensors::from_bytes(frame(R"({"x":{"dtype":"F64","shape":[1],"data_offsets":[0,8]},)"
                                                R"("y":{"dtype":"F64","shape":[0],"data_offsets":[8,8]}})",
                                                d8)));
}
