#pragma once
// Test helpers shared by the field tests: group sizes, random goals and poses inside the domain, exact motion along
// a constant velocity, an Euler field file as editable tensors + metadata, the check that a file is refused, and
// random bit flips of a file. Header-only (inline).
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <Eigen/SVD>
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

inline std::string num(double v) {
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

inline Eigen::Matrix3d random_rotation(std::mt19937& gen) {
  std::normal_distribution<double> n;
  Eigen::Quaterniond q(n(gen), n(gen), n(gen), n(gen));
  q.normalize();
  return q.toRotationMatrix();
}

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
inline Eigen::MatrixXd random_target(Group g, std::mt19937& gen) {
  std::uniform_real_distribution<double> u(-1, 1);
  switch (g) {
    case Group::SO2: return rot2(2.5 * u(gen));
    case Group::SO3: return random_rotation(gen);
    case Group::SE2: {
      Eigen::Matrix3d H = Eigen::Matrix3d::Identity();
      H.topLeftCorner<2, 2>() = rot2(2.5 * u(gen));
      H(0, 2) = u(gen);
      H(1, 2) = u(gen);
      return H;
    }
    case Group::SE3: {
      Eigen::Matrix4d H = Eigen::Matrix4d::Identity();
      H.topLeftCorner<3, 3>() = random_rotation(gen);
      H.block<3, 1>(0, 3) = Eigen::Vector3d(u(gen), u(gen), u(gen));
      return H;
    }
    case Group::S2: {
      std::normal_distribution<double> n;
      Eigen::Vector3d b(n(gen), n(gen), n(gen));
      return b.normalized();
    }
  }
  return {};
}

// A pose whose normalised chart coordinates lie inside the domain (|u_i| < frac, angle < frac pi).
inline Eigen::MatrixXd random_pose(Group g, const Eigen::MatrixXd& T, const std::vector<double>& bounds,
                                   std::mt19937& gen, double frac = 0.9) {
  std::uniform_real_distribution<double> u(-frac, frac);
  std::normal_distribution<double> n;
  auto rotvec = [&]() {
    Eigen::Vector3d a(n(gen), n(gen), n(gen));
    return Eigen::Vector3d(a.normalized() * kPi * std::abs(u(gen)));
  };
  switch (g) {
    case Group::SO2: return T * rot2(kPi * u(gen));
    case Group::SO3: return T * exp3(rotvec());
    case Group::SE2: {
      Eigen::Matrix3d H = Eigen::Matrix3d::Identity();
      H.topLeftCorner<2, 2>() = T.topLeftCorner<2, 2>() * rot2(kPi * u(gen));
      H.block<2, 1>(0, 2) = T.block<2, 1>(0, 2) + T.topLeftCorner<2, 2>() * Eigen::Vector2d(u(gen) * bounds[0], u(gen) * bounds[1]);
      return H;
    }
    case Group::SE3: {
      Eigen::Matrix4d H = Eigen::Matrix4d::Identity();
      H.topLeftCorner<3, 3>() = T.topLeftCorner<3, 3>() * exp3(rotvec());
      H.block<3, 1>(0, 3) = T.block<3, 1>(0, 3) + T.topLeftCorner<3, 3>() * Eigen::Vector3d(u(gen) * bounds[0],
                                                                                            u(gen) * bounds[1],
                                                                                            u(gen) * bounds[2]);
      return H;
    }
    case Group::S2: {
      const Eigen::Vector3d b = T.col(0);
      while (true) {
        Eigen::Vector3d x(n(gen), n(gen), n(gen));
        x.normalize();
        if (std::acos(std::clamp(x.dot(b), -1.0, 1.0)) < frac * kPi) return x;
      }
    }
  }
  return {};
}

// The pose reached from x after time t along the constant public velocity v (exact group motion).
inline Eigen::MatrixXd move(Group g, const Eigen::MatrixXd& x, const VectorField::Vector& v, double t) {
  switch (g) {
    case Group::SO2: return rot2(v(0) * t) * x;
    case Group::SO3: return exp3(v.head<3>() * t) * x;
    case Group::SE2: {
      Eigen::MatrixXd y = x;
      y.topLeftCorner<2, 2>() = rot2(v(2) * t) * x.topLeftCorner<2, 2>();
      y.block<2, 1>(0, 2) += v.head<2>() * t;
      return y;
    }
    case Group::SE3: {
      Eigen::MatrixXd y = x;
      y.topLeftCorner<3, 3>() = exp3(v.tail<3>() * t) * x.topLeftCorner<3, 3>();
      y.block<3, 1>(0, 3) += v.head<3>() * t;
      return y;
    }
    case Group::S2: {
      const Eigen::Vector3d p = x.col(0), w = v.head<3>();
      const double s = w.norm();
      if (s == 0) return x;
      return Eigen::MatrixXd(std::cos(s * t) * p + std::sin(s * t) * (w / s));
    }
  }
  return x;
}

// A field file, as tensors + metadata (so tests can corrupt either before encoding).
struct FieldFile {
  std::map<std::string, RawTensor> tensors;
  std::map<std::string, std::string> meta;
  std::string bytes() const { return encode(tensors, meta); }
};

inline std::vector<double> row_major(const Eigen::MatrixXd& M) {
  std::vector<double> v;
  for (int r = 0; r < M.rows(); ++r)
    for (int c = 0; c < M.cols(); ++c) v.push_back(M(r, c));
  return v;
}

inline std::vector<double> bounds_of(const VectorField& f) {
  std::vector<double> b;
  for (int i = 0; i < f.position_dim(); ++i) b.push_back(f.chart_scale()(i));
  return b;
}

inline double rel_err(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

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
inline void add_chart_and_latent_tensors(FieldFile& f, int d, const std::vector<double>& bounds, double kappa,
                                         const std::vector<double>& rates, double latent_speed) {
  std::vector<double> D(bounds);
  D.resize(d, kPi);
  f.tensors["chart_scale"] = f64({d}, D);
  if (rates.empty()) {
    f.tensors["kappa"] = f64({1}, {kappa});
  } else {
    std::vector<double> k(rates);
    for (double& x : k) x *= kappa;
    f.tensors["kappa"] = f64({d}, k);
  }
  if (latent_speed > 0) f.tensors["latent_speed"] = f64({1}, {latent_speed});
}

// Adds a speed factor s(w) = exp(mid + half tanh(n(w))) in [lo, hi]: tensors speed.k.weight/bias (a random tanh
// MLP d -> hidden... -> 1, weights ~ scale N(0, 1)) and speed_range, and says format_version 3.
inline void add_speed_factor(FieldFile& f, int d, const std::vector<int>& hidden, double lo, double hi,
                             unsigned seed, double scale = 1.0) {
  std::mt19937 gen(seed);
  std::normal_distribution<double> n;
  std::vector<int> sizes = {d};
  sizes.insert(sizes.end(), hidden.begin(), hidden.end());
  sizes.push_back(1);
  for (std::size_t k = 0; k + 1 < sizes.size(); ++k) {
    std::vector<double> w(static_cast<std::size_t>(sizes[k + 1]) * sizes[k]), b(sizes[k + 1]);
    for (double& x : w) x = scale * n(gen);
    for (double& x : b) x = scale * n(gen);
    f.tensors["speed." + std::to_string(k) + ".weight"] = f64({sizes[k + 1], sizes[k]}, w);
    f.tensors["speed." + std::to_string(k) + ".bias"] = f64({sizes[k + 1]}, b);
  }
  f.tensors["speed_range"] = f64({2}, {lo, hi});
  f.meta["format_version"] = "3";
}

// The file with tensor `name` replaced (or added) / removed: the bad-file tests' mutations.
inline FieldFile with_tensor(FieldFile f, const std::string& name, RawTensor t) {
  f.tensors[name] = std::move(t);
  return f;
}
inline FieldFile without_tensor(FieldFile f, const std::string& name) {
  f.tensors.erase(name);
  return f;
}

inline FieldFile make_field(Spec spec) {
  std::mt19937 gen(spec.seed);
  std::normal_distribution<double> n;
  const Group g = spec.group;
  const int d = tangent_dim(g), np = position_dim(g);
  if (spec.bounds.empty()) spec.bounds = {0.5, 0.7, 0.9};
  spec.bounds.resize(np);
  if (spec.target.size() == 0) {
    std::mt19937 tgen(spec.seed + 7919);  // its own stream: the weights do not depend on whether a goal is given
    spec.target = random_target(g, tgen);
  }
  const double L = g == Group::SE2 ? 4.0 : g == Group::SE3 ? 6.0 : 2.0;
  const double dt = 1.0 / spec.steps;

  FieldFile f;
  std::vector<int> sizes = {d};
  sizes.insert(sizes.end(), spec.hidden.begin(), spec.hidden.end());
  sizes.push_back(d);
  for (std::size_t i = 0; i + 1 < sizes.size(); ++i) {
    Eigen::MatrixXd W(sizes[i + 1], sizes[i]);
    for (int r = 0; r < W.rows(); ++r)
      for (int c = 0; c < W.cols(); ++c) W(r, c) = n(gen);
    W /= Eigen::JacobiSVD<Eigen::MatrixXd>(W).singularValues()(0);  // spectral norm 1
    std::vector<double> b(sizes[i + 1]);
    for (double& x : b) x = 0.7 * n(gen);
    f.tensors["psi." + std::to_string(i) + ".weight"] = f64({W.rows(), W.cols()}, row_major(W));
    f.tensors["psi." + std::to_string(i) + ".bias"] = f64({W.rows()}, b);
  }
  if (g == Group::S2) {
    f.tensors["target"] = f64({3}, row_major(spec.target));
  } else {
    f.tensors["target"] = f64({spec.target.rows(), spec.target.cols()}, row_major(spec.target));
  }
  add_chart_and_latent_tensors(f, d, spec.bounds, spec.kappa, spec.rates, spec.latent_speed);
  f.tensors["psi_scale"] = f64({1}, {spec.gamma / (dt * L)});

  std::string hidden, bounds;
  for (std::size_t i = 0; i < spec.hidden.size(); ++i) hidden += (i ? "," : "") + std::to_string(spec.hidden[i]);
  for (std::size_t i = 0; i < spec.bounds.size(); ++i) bounds += (i ? "," : "") + num(spec.bounds[i]);
  f.meta = {{"format", "liesvf-field"},
            {"format_version", "1"},
            {"group", liesvf::group_name(g)},
            {"steps", std::to_string(spec.steps)},
            {"dt", num(dt)},
            {"activation", "tanh"},
            {"hidden", hidden},
            {"bounds", bounds},
            {"gamma", num(spec.gamma)},
            {"lipschitz_alpha", num(L)},
            {"liesvf_version", "test"}};
  return f;
}

inline VectorField field_for(Group g, unsigned seed = 1, Spec spec = Spec()) {
  spec.group = g;
  spec.seed = seed;
  return VectorField::from_bytes(make_field(spec).bytes());
}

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
inline BitFlips random_bit_flips(const std::string& bytes, int trials, unsigned seed) {
  std::mt19937 gen(seed);
  BitFlips r;
  for (int trial = 0; trial < trials; ++trial) {
    std::string b = bytes;
    for (int k = 0; k < 1 + trial % 3; ++k) {
      const std::size_t pos = std::uniform_int_distribution<std::size_t>(0, b.size() - 1)(gen);
      b[pos] = static_cast<char>(b[pos] ^ (1 << std::uniform_int_distribution<int>(0, 7)(gen)));
    }
    try {
      const VectorField f = VectorField::from_bytes(b);
      ++r.loaded;
      VectorField::Workspace ws(f);
      (void)f.velocity(ws, f.target());  // whatever loaded must evaluate
    } catch (const liesvf::FormatError&) {
      ++r.rejected;
    } catch (const liesvf::ModelError&) {
      ++r.rejected;
    }
  }
  return r;
}

}  // namespace liesvf_test
