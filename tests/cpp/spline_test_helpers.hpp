#pragma once
// Test helpers for spline-flow fields (format_version 2): a random spline field file as editable tensors + metadata,
// with the certificate of docs/conventions.md computed from the text, independently of cpp/src/field/spline_flow.cpp.
// Compiled once, in spline_test_helpers.cpp (the liesvf_test_support library).
#include <Eigen/Core>
#include <vector>

#include "field_test_helpers.hpp"
#include "liesvf/field/vector_field.hpp"

namespace liesvf_test {

struct SplineSpec {
  Group group = Group::SO3;
  int layers = 0;                    // 0: 2 d
  int bins = 8;
  std::vector<int> hidden = {8, 8};  // conditioner widths (SO2 has no conditioner)
  double log_slope = 0.8;            // E
  double lipschitz = 3.0;            // L_c
  double bias_scale = 1.0;           // biases ~ bias_scale N(0, 1); 100: saturated conditioners, extreme splines
  double kappa = 1.3;
  std::vector<double> rates;         // per-axis latent rates (kappa [d] = kappa * rates); empty: kappa [1]
  double latent_speed = 0;           // > 0: the latent_speed tensor
  std::vector<int> speed_hidden;     // with speed_factor: the speed factor's hidden widths
  bool speed_factor = false;         // a speed factor in [0.25, 3] (format_version 3)
  Eigen::MatrixXd target;            // default: a random one
  unsigned seed = 1;
};

/// The identity of the group (S2: the north pole), whose chart at itself is exactly 0.
Eigen::MatrixXd identity_target(Group g);

int layers_of(const SplineSpec& s);

/// The certificate of docs/conventions.md, written from the text (the 2x2 singular value by an SVD).
liesvf::ConditioningBounds certificate(int d, int np, int layers, double E, double Lc);

FieldFile make_spline_field(SplineSpec spec);

VectorField spline_field(Group g, unsigned seed = 1, SplineSpec spec = SplineSpec());

}  // namespace liesvf_test
