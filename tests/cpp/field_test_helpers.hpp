#pragma once
// Test helpers shared by the field tests: group sizes, random goals and poses inside the domain, exact motion along
// a constant velocity, an Euler field file as editable tensors + metadata, the check that a file is refused, and
// random bit flips of a file. Defined in field_test_helpers.cpp (the liesvf_test_support library: compiled once,
// not in every test file).
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "liesvf/errors.hpp"
#include "liesvf/field/vector_field.hpp"
#include "safetensors_writer.hpp"

namespace liesvf_test {

using liesvf::Group;
using liesvf::VectorField;

inline constexpr double kPi = 3.14159265358979323846;

inline int tangent_dim(Group g) { return liesvf::group_facts(g).tangent_dim; }  // the library's table
inline int position_dim(Group g) { return liesvf::group_facts(g).position_dim; }

std::string num(double v);

Eigen::Matrix3d random_rotation(std::mt19937& gen);

inline Eigen::Matrix2d rot2(double t) {
  Eigen::Matrix2d R;
  R << std::cos(t), -std::sin(t), std::sin(t), std::cos(t);
  return R;
}

inline Eigen::Matrix3d exp3(const Eigen::Vector3d& w) {
  const double t = w.norm();
  if (t == 0) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(t, w / t).toRotationMatrix();
}

// A goal that is far from the identity / north pole.
Eigen::MatrixXd random_target(Group g, std::mt19937& gen);

// A pose whose normalised chart coordinates lie inside the domain (|u_i| < frac, angle < frac pi).
Eigen::MatrixXd random_pose(Group g, const Eigen::MatrixXd& T, const std::vector<double>& bounds,
                            std::mt19937& gen, double frac = 0.9);

// The pose reached from x after time t along the constant public velocity v (exact group motion).
Eigen::MatrixXd move(Group g, const Eigen::MatrixXd& x, const VectorField::Vector& v, double t);

// A field file, as tensors + metadata (so tests can corrupt either before encoding).
struct FieldFile {
  std::map<std::string, RawTensor> tensors;
  std::map<std::string, std::string> meta;
  std::string bytes() const;
};

std::vector<double> row_major(const Eigen::MatrixXd& M);

std::vector<double> bounds_of(const VectorField& f);

double rel_err(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b);

// An Euler field file (format_version 1) with random spectrally normalised weights.
struct Spec {
  Group group = Group::SO3;
  std::vector<int> hidden = {8, 8};
  int steps = 4;
  double gamma = 0.8;
  double kappa = 1.3;
  std::vector<double> rates;   // per-axis latent rates (a [d] kappa = kappa * rates); empty: one kappa [1]
  double latent_speed = 0;     // > 0: the latent_speed tensor; 0: none (no speed limit)
  std::vector<double> bounds;  // SE only; default 0.5, 0.7, 0.9
  Eigen::MatrixXd target;      // default: a random one
  unsigned seed = 1;
};


// The tensors every field file has besides its flow: chart_scale (bounds, then pi), kappa ([1], or [d] = kappa *
// rates) and, when latent_speed > 0, latent_speed.
void add_chart_and_latent_tensors(FieldFile& f, int d, const std::vector<double>& bounds, double kappa,
                                  const std::vector<double>& rates, double latent_speed);

// Adds a speed factor s(w) = exp(mid + half tanh(n(w))) in [lo, hi]: tensors speed.k.weight/bias (a random tanh
// MLP d -> hidden... -> 1, weights ~ scale N(0, 1)) and speed_range, and says format_version 3.
void add_speed_factor(FieldFile& f, int d, const std::vector<int>& hidden, double lo, double hi,
                      unsigned seed, double scale = 1.0);

// The file with tensor `name` replaced (or added) / removed: the bad-file tests' mutations.
FieldFile with_tensor(FieldFile f, const std::string& name, RawTensor t);
FieldFile without_tensor(FieldFile f, const std::string& name);

FieldFile make_field(Spec spec);

VectorField field_for(Group g, unsigned seed = 1, Spec spec = Spec());

// Loading f must throw E (whose message contains needle, when given).
template <class E>
inline void expect_load_error(const FieldFile& f, const std::string& why, const std::string& needle = "") {
  try {
    VectorField::from_bytes(f.bytes());
    ADD_FAILURE() << why << ": loaded";
  } catch (const E& e) {
    if (!needle.empty()) {
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << why << ": " << e.what();
    }
  } catch (const std::exception& e) {
    ADD_FAILURE() << why << ": wrong exception: " << e.what();
  }
}

// Loads `trials` copies of `bytes` with 1-3 random bits flipped: each must load (and then evaluate at its target
// without throwing) or throw FormatError / ModelError; any other exception fails the calling test.
struct BitFlips {
  int loaded = 0, rejected = 0;
};
BitFlips random_bit_flips(const std::string& bytes, int trials, unsigned seed);

}  // namespace liesvf_test
