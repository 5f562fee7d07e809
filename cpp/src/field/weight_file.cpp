// Checked reading of a field file's metadata and tensors: see weight_file.hpp.
#include "weight_file.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>

#include "liesvf/errors.hpp"

namespace liesvf::detail {

// ---------------------------------------------------------------------------------------------------------------
// metadata parsing

const std::string& meta(const std::map<std::string, std::string>& md, const std::string& key) {
  const auto it = md.find(key);
  if (it == md.end()) throw ModelError("field: metadata '" + key + "' is missing");
  return it->second;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  return s.substr(b, s.find_last_not_of(" \t") - b + 1);
}

long long meta_int(const std::map<std::string, std::string>& md, const std::string& key) {
  long long v = 0;
  if (!parse_number(meta(md, key), v)) throw ModelError("field: metadata '" + key + "' is not an integer");
  return v;
}

double meta_double(const std::map<std::string, std::string>& md, const std::string& key) {
  double v = 0;
  if (!parse_number(meta(md, key), v) || !std::isfinite(v))
    throw ModelError("field: metadata '" + key + "' is not a finite number");
  return v;
}

std::vector<std::string> split_commas(const std::string& s) {
  std::vector<std::string> out;
  if (trim(s).empty()) return out;
  std::size_t start = 0;
  while (true) {
    const std::size_t comma = s.find(',', start);
    out.push_back(s.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  return out;
}

bool close_rel(double a, double b, double rel) { return std::abs(a - b) <= rel * std::max(std::abs(a), std::abs(b)); }

// A certificate bound written in the file against the recomputed one: relative kBoundTol, but a product over many
// layers can leave the normal range (s_max^L overflows, s_min^L underflows), where an infinite bound must be
// exactly infinite and an underflowed one (0 or subnormal: few significant digits) must have underflowed in both.
bool same_bound(double file, double want) {
  if (std::isinf(file) || std::isinf(want)) return file == want;
  if (close_rel(file, want, kBoundTol)) return true;
  const double tiny = std::numeric_limits<double>::min();
  return file >= 0 && file < tiny && want >= 0 && want < tiny;
}

const Tensor& tensor_with_shape(const SafeTensors& st, const std::string& name, const std::vector<std::int64_t>& shape) {
  const Tensor& t = st.at(name);
  if (t.shape != shape) {
    std::ostringstream os;
    os << "field: tensor '" << name << "' has shape [";
    for (std::size_t i = 0; i < t.shape.size(); ++i) os << (i ? "," : "") << t.shape[i];
    os << "], expected [";
    for (std::size_t i = 0; i < shape.size(); ++i) os << (i ? "," : "") << shape[i];
    os << "]";
    throw ModelError(os.str());
  }
  if (t.dtype != Tensor::DType::F64)  // docs/conventions.md: all F64 (F32 would not keep sigma_max <= 1 + 1e-9)
    throw ModelError("field: tensor '" + name + "' is not F64");
  for (double v : t.data)
    if (!std::isfinite(v)) throw ModelError("field: tensor '" + name + "' contains NaN or inf");
  return t;
}

// The weight matrix `name` [out x in] (row-major in the file), checked against the Lipschitz certificate:
// sigma_max <= 1 + kSpectralTol.
// The matrix tensor `name` [out x in] (row-major in the file), shape- and finiteness-checked.
Eigen::MatrixXd matrix_tensor(const SafeTensors& st, const std::string& name, int out, int in) {
  const Tensor& w = tensor_with_shape(st, name, {out, in});
  Eigen::MatrixXd W(out, in);
  for (int r = 0; r < out; ++r)
    for (int c = 0; c < in; ++c) W(r, c) = w.data[static_cast<std::size_t>(r) * in + c];
  return W;
}

// sigma_max(W) = sqrt(lambda_max) of the smaller Gram matrix: relative error ~ n eps, as an SVD's, and
// milliseconds at 512x512 (JacobiSVD: 8 s); BDCSVD cost 74 s of compile time at -O3 in every build tree.
namespace {
double largest_singular_value(const Eigen::MatrixXd& W) {
  if (W.size() == 0) return 0.0;
  const Eigen::MatrixXd G = W.rows() >= W.cols() ? Eigen::MatrixXd(W.transpose() * W) : Eigen::MatrixXd(W * W.transpose());
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(G, Eigen::EigenvaluesOnly);
  return std::sqrt(std::max(eig.eigenvalues().maxCoeff(), 0.0));
}
}  // namespace

Eigen::MatrixXd spectrally_normalised_weight(const SafeTensors& st, const std::string& name, int out, int in) {
  Eigen::MatrixXd W = matrix_tensor(st, name, out, in);
  const double sigma = largest_singular_value(W);
  if (!(sigma <= 1.0 + kSpectralTol)) {
    std::ostringstream os;
    os.precision(17);
    os << "field: Lipschitz certificate fails: sigma_max(" << name << ") = " << sigma << " > 1";
    throw ModelError(os.str());
  }
  return W;
}

Eigen::VectorXd vector_tensor(const SafeTensors& st, const std::string& name, int size) {
  return Eigen::Map<const Eigen::VectorXd>(tensor_with_shape(st, name, {size}).data.data(), size);
}

// The file's tensors must be exactly `expected` (hint: what the metadata implies, for the message).
void check_tensor_set(const SafeTensors& st, const std::set<std::string>& expected, const std::string& hint) {
  for (const auto& kv : st.tensors())
    if (!expected.count(kv.first)) throw ModelError("field: unexpected tensor '" + kv.first + "' (" + hint + ")");
  for (const std::string& name : expected)
    if (!st.contains(name)) throw ModelError("field: tensor '" + name + "' is missing (" + hint + ")");
}

long long meta_int_in(const std::map<std::string, std::string>& md, const std::string& key, long long lo,
                      long long hi) {
  const long long v = meta_int(md, key);
  if (v < lo || v > hi)
    throw ModelError("field: " + key + " = " + std::to_string(v) + " is outside [" + std::to_string(lo) + ", " +
                     std::to_string(hi) + "]");
  return v;
}

// A finite number in [lo, hi], or in (lo, hi] when lo_open.
double meta_double_in(const std::map<std::string, std::string>& md, const std::string& key, double lo, double hi,
                      bool lo_open) {
  const double v = meta_double(md, key);
  if (!(lo_open ? v > lo : v >= lo) || !(v <= hi)) {
    std::ostringstream os;
    os << "field: " << key << " = " << meta(md, key) << " is outside " << (lo_open ? "(" : "[") << lo << ", " << hi
       << "]";
    throw ModelError(os.str());
  }
  return v;
}

std::string spline_tensor(std::size_t layer, std::size_t k, const char* what) {
  return "flow." + std::to_string(layer) + ".cond." + std::to_string(k) + "." + what;
}

}  // namespace liesvf::detail
