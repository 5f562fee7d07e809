#pragma once
// Internal (not installed): the immutable data of a loaded field, detail::FieldModel (shared by VectorField
// copies), the goal pre-digested for the chart (Frame) and the group table (GroupInfo). The loader (loader.cpp)
// writes a FieldModel once; every other source of cpp/src/field only reads it.
#include <Eigen/Core>
#include <array>
#include <map>
#include <string>
#include <vector>

#include "liesvf/field/vector_field.hpp"
#include "spline_flow.hpp"

namespace liesvf {

// The field sources' shorthands.
using Vector = VectorField::Vector;
using Matrix = VectorField::Matrix;
using PoseRef = VectorField::PoseRef;

namespace detail {

// The goal, pre-digested for the chart: rotation block and translation (SO2/SE2 use the top-left 2x2 / first
// two entries); for S2, R = R_b (s2::base_rotation) and p = b.
struct Frame {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
};

struct GroupInfo {
  int d, m, np, rows, cols;
  double lipschitz_alpha;
};

/// The sizes and L_alpha of group g (groups.cpp).
GroupInfo info(Group g);

struct FieldModel {
  Group group;
  int d, m, np, rows, cols;
  Eigen::MatrixXd target;
  Frame frame;
  FlowType flow = FlowType::Euler;
  std::vector<int> hidden;  // psi's hidden widths (Euler), every conditioner's (spline)
  Vector D;   // chart_scale
  Vector f0;  // F(0): the latent equilibrium y* = D F(0) in normalised units (exactly 0 for the Euler flow)
  Vector kappa;        // latent rates K (d): y_dot = -sigma(y) K (y - y*)
  double kappa_min;    // min_i K_i: the slowest rate
  double latent_speed; // v of sigma(y) = (1 + |K (y - y*)|^2 / v^2)^-1/2; +inf: sigma = 1 (y_dot = -kappa y)
  // speed factor s(w) = exp(mid + half tanh(n(w))), w = F(u) - F(0), n a tanh MLP d -> ... -> 1 (empty: s = 1)
  std::vector<Eigen::MatrixXd> speed_W;  // speed.k.weight [out x in]
  std::vector<Eigen::VectorXd> speed_b;  // speed.k.bias [out]
  std::array<double, 2> speed_range{1.0, 1.0};
  double speed_log_mid = 0, speed_log_half = 0;
  ConditioningBounds conditioning{};
  // Euler flow (zero / empty for spline files)
  std::vector<Eigen::MatrixXd> W;  // psi.i.weight [out x in]
  std::vector<std::vector<double>> Wp;  // W packed for the SIMD GEMM (detail::pack_weights), empty without one
  std::vector<Eigen::VectorXd> b;  // psi.i.bias [out]
  Vector n0;  // N(0), subtracted so that psi(0) = 0 exactly
  double s = 0, dt = 0, gamma = 0, lipschitz_alpha = 0;
  int steps = 0;
  // spline flow (empty for Euler files)
  SplineFlow spline;
  std::map<std::string, std::string> metadata;
};

}  // namespace detail
}  // namespace liesvf
