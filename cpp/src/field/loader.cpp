// The field-file loader: a validated FieldModel from a file's tensors and metadata (FieldKernels::build), and the
// public VectorField::load / from_bytes. What the file must contain is docs/conventions.md ("Weight files"); the
// checked reading of single values and tensors is weight_file.cpp's.
#include <cmath>
#include <limits>
#include <memory>
#include <set>
#include <sstream>
#include <string>
#include <utility>

#include "chart.hpp"
#include "field_kernels.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/safetensors.hpp"
#include "simd_kernels.hpp"
#include "weight_file.hpp"

namespace liesvf {

namespace detail {

namespace {

constexpr double kPi = 3.14159265358979323846;

using Metadata = std::map<std::string, std::string>;

// --- speed factor: speed_range [2] and speed.k.weight/bias, k = 0..n-1, a chain d -> H_0 -> ... -> 1
constexpr int kMaxSpeedLayers = 16;

int speed_layer_count(const SafeTensors& st) {
  int n = 0;
  while (n <= kMaxSpeedLayers && st.contains("speed." + std::to_string(n) + ".weight")) ++n;
  if (n == 0) throw ModelError("field: speed_range is given but tensor 'speed.0.weight' is missing");
  if (n > kMaxSpeedLayers)
    throw ModelError("field: the speed factor has more than " + std::to_string(kMaxSpeedLayers) + " layers");
  return n;
}

void add_speed_tensors(const SafeTensors& st, std::set<std::string>& names) {
  names.insert("speed_range");
  const int n = speed_layer_count(st);
  for (int k = 0; k < n; ++k) {
    names.insert("speed." + std::to_string(k) + ".weight");
    names.insert("speed." + std::to_string(k) + ".bias");
  }
}

void read_speed_factor(FieldModel& m, const SafeTensors& st) {
  const Tensor& r = tensor_with_shape(st, "speed_range", {2});
  const double lo = r.data[0], hi = r.data[1];
  if (!(lo > 0) || !(hi > lo) || !std::isfinite(hi))
    throw ModelError("field: speed_range must be 0 < s_min < s_max < inf");
  m.speed_range = {lo, hi};
  m.speed_log_mid = 0.5 * (std::log(lo) + std::log(hi));
  m.speed_log_half = 0.5 * (std::log(hi) - std::log(lo));
  const int n = speed_layer_count(st);
  int in = m.d;
  for (int k = 0; k < n; ++k) {
    const std::string p = "speed." + std::to_string(k);
    const auto& shape = st.at(p + ".weight").shape;
    const bool last = k == n - 1;
    if (shape.size() != 2 || shape[1] != in || (last && shape[0] != 1) || shape[0] < 1 || shape[0] > 4096)
      throw ModelError("field: tensor '" + p + ".weight' must be [" + (last ? std::string("1") : "H") + ", " +
                       std::to_string(in) + "] (H in [1, 4096]): the speed factor maps the latent (" +
                       std::to_string(m.d) + ") to one number");
    const int out = static_cast<int>(shape[0]);
    m.speed_W.push_back(matrix_tensor(st, p + ".weight", out, in));
    m.speed_b.push_back(vector_tensor(st, p + ".bias", out));
    in = out;
  }
}

// Metadata `flow`: absent or "euler" (every format_version), "spline" (format_version 2 on).
FlowType flow_type(const Metadata& md, long long version) {
  const auto it = md.find("flow");
  if (it == md.end() || it->second == "euler") return FlowType::Euler;
  if (it->second != "spline")
    throw ModelError("field: metadata flow = '" + it->second + "' is neither 'euler' nor 'spline'");
  if (version < 2)
    throw ModelError("field: a spline file (flow = spline) needs format_version 2, it says " +
                     std::to_string(version));
  return FlowType::Spline;
}

// --- Euler flow: steps, dt, L_alpha, psi_scale, psi.* and the gamma certificate
void read_euler_metadata(FieldModel& m, const Metadata& md, const GroupInfo& gi) {
  m.steps = static_cast<int>(meta_int_in(md, "steps", 1, kMaxSteps));
  m.dt = 1.0 / m.steps;
  const double dt_meta = meta_double(md, "dt");
  if (!close_rel(dt_meta, m.dt, 1e-12))
    throw ModelError("field: dt = " + meta(md, "dt") + " is not 1/steps (steps = " + std::to_string(m.steps) + ")");
  m.lipschitz_alpha = meta_double(md, "lipschitz_alpha");
  if (m.lipschitz_alpha != gi.lipschitz_alpha)
    throw ModelError("field: lipschitz_alpha = " + meta(md, "lipschitz_alpha") + ", but L_alpha is " +
                     std::to_string(gi.lipschitz_alpha) + " for " + group_name(m.group));
  meta_double(md, "gamma");  // present and a number; compared with the certificate once psi_scale is read
}

void add_euler_tensors(const FieldModel& m, std::set<std::string>& names) {
  names.insert("psi_scale");
  for (std::size_t i = 0; i <= m.hidden.size(); ++i) {
    names.insert("psi." + std::to_string(i) + ".weight");
    names.insert("psi." + std::to_string(i) + ".bias");
  }
}

void read_euler_weights(FieldModel& m, const SafeTensors& st, const Metadata& md) {
  m.s = tensor_with_shape(st, "psi_scale", {1}).data[0];
  if (!(m.s > 0)) throw ModelError("field: psi_scale must be > 0");
  const std::size_t L = m.hidden.size();
  for (std::size_t i = 0; i <= L; ++i) {
    const int in = i == 0 ? m.d : m.hidden[i - 1];
    const int out = i == L ? m.d : m.hidden[i];
    const std::string p = "psi." + std::to_string(i);
    Eigen::MatrixXd W = spectrally_normalised_weight(st, p + ".weight", out, in);
    m.b.push_back(vector_tensor(st, p + ".bias", out));
    m.Wp.push_back(detail::pack_weights(W.data(), W.rows(), W.cols()));
    m.W.push_back(std::move(W));
  }

  m.gamma = m.dt * m.s * m.lipschitz_alpha;
  if (!(m.gamma <= kFieldGammaMax + kCertificateTol)) {
    std::ostringstream os;
    os.precision(17);
    os << "field: Lipschitz certificate fails: dt * psi_scale * lipschitz_alpha = " << m.gamma << " > gamma_max "
       << kFieldGammaMax;
    throw ModelError(os.str());
  }
  if (!close_rel(m.gamma, meta_double(md, "gamma"), 1e-9))
    throw ModelError("field: metadata gamma = " + meta(md, "gamma") + " disagrees with dt * psi_scale * L_alpha = " +
                     std::to_string(m.gamma));
  // every step's Jacobian I + dt grad h has singular values in [1 - gamma, 1 + gamma] (dt Lip(h) <= gamma)
  const double lo = 1.0 - m.gamma, hi = 1.0 + m.gamma;
  m.conditioning = {lo, hi, std::pow(lo, m.d * m.steps), std::pow(hi, m.d * m.steps), std::pow(lo, m.steps),
                    std::pow(hi, m.steps)};
}

// --- spline flow: its sizes and certificate, flow.{l}.cond.{k}.*, the rates on the ball
void read_spline_metadata(FieldModel& m, const Metadata& md) {
  SplineFlow& sf = m.spline;
  sf.d = m.d;
  sf.np = m.np;
  sf.hidden = m.hidden;
  const int layers = static_cast<int>(meta_int_in(md, "flow_layers", 1, kMaxFlowLayers));
  sf.bins = static_cast<int>(meta_int_in(md, "spline_bins", 2, kMaxSplineBins));
  sf.log_slope = meta_double_in(md, "spline_log_slope", 0.0, kMaxLogSlope, false);
  sf.lipschitz = meta_double_in(md, "conditioner_lipschitz", 0.0, kMaxConditionerLipschitz, true);
  if (m.d == 1 && !m.hidden.empty())
    throw ModelError("field: a spline flow on " + std::string(group_name(m.group)) +
                     " (d = 1) has no conditioner network: metadata hidden must be empty, not '" +
                     meta(md, "hidden") + "'");
  sf.layers.resize(static_cast<std::size_t>(layers));
  for (int l = 0; l < layers; ++l) sf.layers[static_cast<std::size_t>(l)].coordinate = l % m.d;

  // The certificate depends on the sizes alone: the file's bound_* entries must be the recomputed ones.
  m.conditioning = spline_certificate(sf.d, sf.np, layers, sf.log_slope, sf.lipschitz);
  const ConditioningBounds& c = m.conditioning;
  const std::pair<const char*, double> certificate[] = {
      {"bound_slope_min", c.slope_min}, {"bound_slope_max", c.slope_max}, {"bound_det_min", c.det_min},
      {"bound_det_max", c.det_max},     {"bound_sigma_min", c.sigma_min}, {"bound_sigma_max", c.sigma_max}};
  for (const auto& [key, want] : certificate) {
    double written = 0;
    if (!parse_number(meta(md, key), written) || !same_bound(written, want)) {
      std::ostringstream os;
      os.precision(17);
      os << "field: metadata " << key << " = '" << meta(md, key)
         << "' disagrees with the recomputed conditioning certificate (" << want << ")";
      throw ModelError(os.str());
    }
  }
}

void add_spline_tensors(const FieldModel& m, std::set<std::string>& names) {
  const SplineFlow& sf = m.spline;
  for (std::size_t l = 0; l < sf.layers.size(); ++l) {
    if (m.d == 1) {
      names.insert(spline_tensor(l, 0, "bias"));
      continue;
    }
    for (std::size_t k = 0; k <= sf.hidden.size(); ++k) {
      names.insert(spline_tensor(l, k, "weight"));
      names.insert(spline_tensor(l, k, "bias"));
    }
  }
}

std::string spline_layout(const FieldModel& m, const Metadata& md) {
  const std::string L = std::to_string(m.spline.layers.size());
  if (m.d == 1) return "a spline file of d = 1 has flow.{l}.cond.0.bias for l < flow_layers = " + L + ", no psi.*";
  return "a spline file has flow.{l}.cond.{k}.weight and .bias for l < flow_layers = " + L + ", k <= " +
         std::to_string(m.hidden.size()) + " (hidden = '" + meta(md, "hidden") + "'), no psi.* or psi_scale";
}

void read_spline_weights(FieldModel& m, const SafeTensors& st) {
  SplineFlow& sf = m.spline;
  const int nout = sf.bins - 1;
  const std::size_t H = sf.hidden.size();
  for (std::size_t l = 0; l < sf.layers.size(); ++l) {
    SplineLayer& layer = sf.layers[l];
    if (m.d == 1) {
      layer.b.push_back(vector_tensor(st, spline_tensor(l, 0, "bias"), nout));
      continue;
    }
    for (std::size_t k = 0; k <= H; ++k) {
      const int in = k == 0 ? m.d - 1 : sf.hidden[k - 1];
      const int out = k == H ? nout : sf.hidden[k];
      layer.W.push_back(spectrally_normalised_weight(st, spline_tensor(l, k, "weight"), out, in));
      layer.b.push_back(vector_tensor(st, spline_tensor(l, k, "bias"), out));
    }
    layer.transpose_weights();
  }
}

// -K (y - y*) keeps the latent ball invariant only if K is a multiple of I on its axes.
void check_ball_rates(const FieldModel& m) {
  for (int i = m.np + 1; i < m.d; ++i)
    if (m.kappa(i) != m.kappa(m.np)) {
      std::ostringstream os;
      os.precision(17);
      os << "field: a spline flow needs equal latent rates on the rotation axes " << m.np << ".." << m.d - 1
         << " (kappa[" << i << "] = " << m.kappa(i) << ", kappa[" << m.np << "] = " << m.kappa(m.np) << ")";
      throw ModelError(os.str());
    }
}

}  // namespace

std::shared_ptr<const FieldModel> FieldKernels::build(const SafeTensors& st) {
  auto mp = std::make_shared<FieldModel>();
  FieldModel& m = *mp;
  m.metadata = st.metadata();
  const auto& md = m.metadata;

  const std::string& format = meta(md, "format");
  if (format != "liesvf-field") throw ModelError("field: metadata format is '" + format + "', not 'liesvf-field'");
  const long long version = meta_int(md, "format_version");
  if (version > kFieldFormatVersion)
    throw ModelError("field: format_version " + std::to_string(version) +
                     " is newer than this liesvf reads (" + std::to_string(kFieldFormatVersion) +
                     "); upgrade liesvf");
  if (version < 1) throw ModelError("field: invalid format_version " + std::to_string(version));
  m.flow = flow_type(md, version);

  m.group = group_from_name(meta(md, "group"));
  const GroupInfo gi = info(m.group);
  m.d = gi.d;
  m.m = gi.m;
  m.np = gi.np;
  m.rows = gi.rows;
  m.cols = gi.cols;

  const std::string& act = meta(md, "activation");
  if (act != "tanh") throw ModelError("field: activation '" + act + "' is not supported (tanh only)");

  for (const std::string& w : split_commas(meta(md, "hidden"))) {
    long long h = 0;
    if (!parse_number(w, h) || h < 1 || h > (1 << 20))
      throw ModelError("field: metadata hidden = '" + meta(md, "hidden") + "' is not a list of positive widths");
    m.hidden.push_back(static_cast<int>(h));
  }

  std::vector<double> bounds;
  const auto bit = md.find("bounds");
  const std::vector<std::string> bparts = bit == md.end() ? std::vector<std::string>{} : split_commas(bit->second);
  for (const std::string& b : bparts) {
    double v = 0;
    if (!parse_number(b, v) || !std::isfinite(v) || !(v > 0))
      throw ModelError("field: metadata bounds = '" + bit->second + "' is not a list of positive numbers");
    bounds.push_back(v);
  }
  if (static_cast<int>(bounds.size()) != m.np)
    throw ModelError(std::string("field: ") + group_name(m.group) + " needs " + std::to_string(m.np) +
                     " bounds, metadata gives " + std::to_string(bounds.size()));

  if (m.flow == FlowType::Euler) {
    read_euler_metadata(m, md, gi);
  } else {
    read_spline_metadata(m, md);
  }

  // --- tensors: exactly the documented set
  std::set<std::string> expected = {"target", "chart_scale", "kappa"};
  const bool has_speed = st.contains("latent_speed");  // optional: absent = no saturation
  if (has_speed) expected.insert("latent_speed");
  const bool has_speed_factor = st.contains("speed_range");  // optional: absent = s = 1
  if (has_speed_factor) {
    if (version < 3)
      throw ModelError("field: a speed factor (tensor speed_range) needs format_version 3, the file says " +
                       std::to_string(version));
    add_speed_tensors(st, expected);
  }
  if (m.flow == FlowType::Euler) {
    add_euler_tensors(m, expected);
    check_tensor_set(st, expected, "hidden = '" + meta(md, "hidden") + "' gives " +
                                       std::to_string(m.hidden.size() + 1) + " layers");
  } else {
    add_spline_tensors(m, expected);
    check_tensor_set(st, expected, spline_layout(m, md));
  }

  const std::vector<std::int64_t> tshape =
      m.group == Group::S2 ? std::vector<std::int64_t>{3} : std::vector<std::int64_t>{m.rows, m.cols};
  const Tensor& t = tensor_with_shape(st, "target", tshape);
  m.target.resize(m.rows, m.cols);
  for (int r = 0; r < m.rows; ++r)
    for (int c = 0; c < m.cols; ++c) m.target(r, c) = t.data[r * m.cols + c];
  const Check tc = check_pose(m, m.target);
  if (tc.fault != Fault::None) {
    try {
      throw_if_bad(m, tc, "target");
    } catch (const Error& e) {
      throw ModelError(std::string("field: ") + e.what());
    }
  }
  m.frame = make_frame(m, m.target);

  const Tensor& cs = tensor_with_shape(st, "chart_scale", {m.d});
  m.D.resize(m.d);
  for (int i = 0; i < m.d; ++i) {
    m.D(i) = cs.data[i];
    const double want = i < m.np ? bounds[i] : kPi;
    if (!(m.D(i) > 0) || !close_rel(m.D(i), want, 1e-12))
      throw ModelError("field: chart_scale[" + std::to_string(i) + "] = " + std::to_string(m.D(i)) +
                       " is not " + (i < m.np ? "the bound " : "pi ") + std::to_string(want));
  }
  // kappa: one rate for every axis ([1], the paper's y_dot = -kappa y) or one per latent axis ([d])
  {
    const auto it = st.tensors().find("kappa");
    const bool per_axis = it->second.shape == std::vector<std::int64_t>{m.d} && m.d != 1;
    const Tensor& k = tensor_with_shape(st, "kappa", {per_axis ? m.d : 1});
    m.kappa.resize(m.d);
    for (int i = 0; i < m.d; ++i) m.kappa(i) = k.data[per_axis ? i : 0];
    // The upper bound keeps -K z finite for every finite chart point (and no demonstration needs more).
    for (int i = 0; i < m.d; ++i)
      if (!(m.kappa(i) > 0) || !(m.kappa(i) <= 1e6)) throw ModelError("field: kappa must be in (0, 1e6]");
    m.kappa_min = m.kappa.minCoeff();
  }
  m.latent_speed = std::numeric_limits<double>::infinity();
  if (has_speed) {
    m.latent_speed = tensor_with_shape(st, "latent_speed", {1}).data[0];
    if (!(m.latent_speed > 0) || !std::isfinite(m.latent_speed))
      throw ModelError("field: latent_speed must be positive and finite");
  }

  if (has_speed_factor) read_speed_factor(m, st);
  if (m.flow == FlowType::Euler) {
    read_euler_weights(m, st, md);
  } else {
    check_ball_rates(m);
    read_spline_weights(m, st);
  }

  Workspace ws;
  size_workspace(m, ws);
  if (m.flow == FlowType::Euler) {
    // N(0), by the very operations N(u) uses (so that psi(0) = 0 exactly).
    m.n0.setZero(m.d);
    mlp(m, ws, Vector::Zero(m.d), m.n0, nullptr);
  }
  // F(0) by the kernel that evaluates F(u), so that the target's latent is exactly 0 (Euler: F(0) = 0 exactly).
  flow(m, ws, Vector::Zero(m.d), m.f0, nullptr);
  return mp;
}

}  // namespace detail

using detail::FieldKernels;

VectorField VectorField::from_bytes(std::string_view bytes) {
  return VectorField(FieldKernels::build(SafeTensors::from_bytes(bytes)));
}

VectorField VectorField::from_bytes(const std::uint8_t* data, std::size_t size) {
  return VectorField(FieldKernels::build(SafeTensors::from_bytes(data, size)));
}

VectorField VectorField::load(const std::string& path) {
  // A NUL inside the name would silently open the file named by its prefix.
  if (path.find('\0') != std::string::npos) throw IoError("field: the path contains a NUL character");
  const SafeTensors st = SafeTensors::load(path);
  try {
    return VectorField(FieldKernels::build(st));
  } catch (const ModelError& e) {
    throw ModelError(std::string(e.what()) + " (in '" + path + "')");
  }
}

}  // namespace liesvf
