// The spline-field test helpers (spline_test_helpers.hpp).
#include "spline_test_helpers.hpp"

#include <Eigen/SVD>
#include <cmath>
#include <random>
#include <string>

#include "reference_linalg.hpp"

namespace liesvf_test {

// The identity of the group (S2: the north pole), whose chart at itself is exactly 0.
Eigen::MatrixXd identity_target(Group g) {
  if (g == Group::S2) return Eigen::Vector3d(0, 0, 1);
  const int n = g == Group::SO2 ? 2 : g == Group::SE3 ? 4 : 3;
  return Eigen::MatrixXd::Identity(n, n);
}

int layers_of(const SplineSpec& s) { return s.layers > 0 ? s.layers : 2 * tangent_dim(s.group); }

// The certificate of docs/conventions.md, written from the text (the 2x2 singular value by an SVD), independently
// of cpp/src/field/spline_flow.cpp.
liesvf::ConditioningBounds certificate(int d, int np, int layers, double E, double Lc) {
  const double s_max = std::exp(2 * E), s_min = std::exp(-2 * E);
  const double c_beta = 8 / (3 * std::sqrt(3.0));
  auto sigma_max = [](double shear, double slope) {
    Eigen::Matrix2d M;
    M << 1, 0, shear, slope;
    return Eigen::JacobiSVD<Eigen::Matrix2d>(M).singularValues()(0);
  };
  liesvf::ConditioningBounds c{s_min, s_max, std::pow(s_min, layers), std::pow(s_max, layers), 1, 1};
  for (int l = 0; l < layers; ++l) {
    const int i = l % d;
    if (d == 1) {
      c.sigma_min *= s_min;
      c.sigma_max *= s_max;
      continue;
    }
    const bool rot = i >= np;
    const int factors = (np - (rot ? 0 : 1)) + ((d - np - (rot ? 1 : 0)) > 0 ? 1 : 0);
    const double shear = 4 * E * (c_beta * std::sqrt(double(factors)) + Lc) + (rot && d - np >= 2 ? 2 * E * s_max : 0);
    c.sigma_min *= s_min / sigma_max(shear, s_min);
    c.sigma_max *= sigma_max(shear, s_max);
  }
  return c;
}

FieldFile make_spline_field(SplineSpec spec) {
  std::mt19937 gen(spec.seed);
  std::normal_distribution<double> n;
  const Group g = spec.group;
  const int d = tangent_dim(g), np = position_dim(g), L = layers_of(spec), nout = spec.bins - 1;
  if (d == 1) spec.hidden.clear();
  std::vector<double> bounds = {0.5, 0.7, 0.9};
  bounds.resize(np);
  std::mt19937 tgen(spec.seed + 7919);
  const Eigen::MatrixXd target = spec.target.size() ? spec.target : random_target(g, tgen);

  FieldFile f;
  auto random_vector = [&](int size) {
    std::vector<double> b(size);
    for (double& x : b) x = spec.bias_scale * n(gen);
    return b;
  };
  for (int l = 0; l < L; ++l) {
    const std::string p = "flow." + std::to_string(l) + ".cond.";
    if (d == 1) {
      f.tensors[p + "0.bias"] = f64({nout}, random_vector(nout));
      continue;
    }
    std::vector<int> sizes = {d - 1};
    sizes.insert(sizes.end(), spec.hidden.begin(), spec.hidden.end());
    sizes.push_back(nout);
    for (std::size_t k = 0; k + 1 < sizes.size(); ++k) {
      Eigen::MatrixXd W(sizes[k + 1], sizes[k]);
      for (int r = 0; r < W.rows(); ++r)
        for (int c = 0; c < W.cols(); ++c) W(r, c) = n(gen);
      W /= spectral_norm(W);  // spectral norm 1
      f.tensors[p + std::to_string(k) + ".weight"] = f64({W.rows(), W.cols()}, row_major(W));
      f.tensors[p + std::to_string(k) + ".bias"] = f64({W.rows()}, random_vector(sizes[k + 1]));
    }
  }
  const std::vector<std::int64_t> target_shape =
      g == Group::S2 ? std::vector<std::int64_t>{3} : std::vector<std::int64_t>{target.rows(), target.cols()};
  f.tensors["target"] = f64(target_shape, row_major(target));
  add_chart_and_latent_tensors(f, d, bounds, spec.kappa, spec.rates, spec.latent_speed);

  std::string hidden, bounds_text;
  for (std::size_t i = 0; i < spec.hidden.size(); ++i) hidden += (i ? "," : "") + std::to_string(spec.hidden[i]);
  for (std::size_t i = 0; i < bounds.size(); ++i) bounds_text += (i ? "," : "") + num(bounds[i]);
  const liesvf::ConditioningBounds c = certificate(d, np, L, spec.log_slope, spec.lipschitz);
  f.meta = {{"format", "liesvf-field"},
            {"format_version", "2"},
            {"flow", "spline"},
            {"group", liesvf::group_name(g)},
            {"activation", "tanh"},
            {"hidden", hidden},
            {"bounds", bounds_text},
            {"flow_layers", std::to_string(L)},
            {"spline_bins", std::to_string(spec.bins)},
            {"spline_log_slope", num(spec.log_slope)},
            {"conditioner_lipschitz", num(spec.lipschitz)},
            {"bound_slope_min", num(c.slope_min)},
            {"bound_slope_max", num(c.slope_max)},
            {"bound_det_min", num(c.det_min)},
            {"bound_det_max", num(c.det_max)},
            {"bound_sigma_min", num(c.sigma_min)},
            {"bound_sigma_max", num(c.sigma_max)},
            {"liesvf_version", "test"}};
  if (spec.speed_factor) add_speed_factor(f, d, spec.speed_hidden, 0.25, 3.0, spec.seed + 31);
  return f;
}

VectorField spline_field(Group g, unsigned seed, SplineSpec spec) {
  spec.group = g;
  spec.seed = seed;
  return VectorField::from_bytes(make_spline_field(spec).bytes());
}

}  // namespace liesvf_test
