#pragma once
// Internal (not installed): reading a field file's metadata values and tensors, each checked (present, parsable,
// finite, of the expected shape and dtype), with the sanity bounds and tolerances of docs/conventions.md ("Weight
// files"). Everything throws ModelError with a message naming the key or tensor (weight_file.cpp). What a field
// file must contain is the loader's (loader.cpp).
#include <Eigen/Core>
#include <charconv>
#include <cstddef>
#include <cstdint>
#include <map>
#include <set>
#include <string>
#include <system_error>
#include <vector>

#include "liesvf/field/safetensors.hpp"

namespace liesvf::detail {

constexpr double kSpectralTol = 1e-9;     // sigma_max(W) <= 1 + this (the exporter divides by the exact SVD norm)
constexpr double kCertificateTol = 1e-12; // dt s L_alpha <= gamma_max + this
constexpr double kBoundTol = 1e-9;        // a spline file's bound_* entries against the recomputed certificate
constexpr int kMaxSteps = 100000;         // sanity bound: far above any useful K, keeps evaluation bounded
// Spline files (sanity bounds of the same kind; docs/conventions.md "Weight files").
constexpr int kMaxFlowLayers = 10000;
constexpr int kMaxSplineBins = 4096;
constexpr double kMaxLogSlope = 20.0;
constexpr double kMaxConditionerLipschitz = 1e6;

// ---------------------------------------------------------------------------------------------------------------
// metadata parsing

const std::string& meta(const std::map<std::string, std::string>& md, const std::string& key);

std::string trim(const std::string& s);

template <class T>
bool parse_number(const std::string& text, T& value) {
  const std::string s = trim(text);
  if (s.empty()) return false;
  const char* end = s.data() + s.size();
  const auto r = std::from_chars(s.data(), end, value);
  return r.ec == std::errc() && r.ptr == end;
}

long long meta_int(const std::map<std::string, std::string>& md, const std::string& key);
double meta_double(const std::map<std::string, std::string>& md, const std::string& key);
std::vector<std::string> split_commas(const std::string& s);
bool close_rel(double a, double b, double rel);
// A certificate bound written in the file against the recomputed one (relative kBoundTol; see weight_file.cpp).
bool same_bound(double file, double want);
long long meta_int_in(const std::map<std::string, std::string>& md, const std::string& key, long long lo,
                      long long hi);
// A finite number in [lo, hi], or in (lo, hi] when lo_open.
double meta_double_in(const std::map<std::string, std::string>& md, const std::string& key, double lo, double hi,
                      bool lo_open);

// ---------------------------------------------------------------------------------------------------------------
// tensors

const Tensor& tensor_with_shape(const SafeTensors& st, const std::string& name, const std::vector<std::int64_t>& shape);
// The matrix tensor `name` [out x in] (row-major in the file), shape- and finiteness-checked.
Eigen::MatrixXd matrix_tensor(const SafeTensors& st, const std::string& name, int out, int in);
// The weight matrix `name` [out x in], checked against the Lipschitz certificate: sigma_max <= 1 + kSpectralTol.
Eigen::MatrixXd spectrally_normalised_weight(const SafeTensors& st, const std::string& name, int out, int in);
Eigen::VectorXd vector_tensor(const SafeTensors& st, const std::string& name, int size);
// The file's tensors must be exactly `expected` (hint: what the metadata implies, for the message).
void check_tensor_set(const SafeTensors& st, const std::set<std::string>& expected, const std::string& hint);
// "flow.{layer}.cond.{k}.{what}"
std::string spline_tensor(std::size_t layer, std::size_t k, const char* what);

}  // namespace liesvf::detail
