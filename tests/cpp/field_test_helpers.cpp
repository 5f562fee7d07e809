// The shared field-test helpers (field_test_helpers.hpp), compiled once into liesvf_test_support.
#include "field_test_helpers.hpp"

#include "reference_linalg.hpp"

namespace liesvf_test {

std::string FieldFile::bytes() const { return encode(tensors, meta); }

std::string num(double v) {
  std::ostringstream os;
  os.precision(17);
  os << v;
  return os.str();
}

Eigen::Matrix3d random_rotation(std::mt19937& gen) {
  std::normal_distribution<double> n;
  Eigen::Quaterniond q(n(gen), n(gen), n(gen), n(gen));
  q.normalize();
  return q.toRotationMatrix();
}

Eigen::MatrixXd random_target(Group g, std::mt19937& gen) {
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

Eigen::MatrixXd random_pose(Group g, const Eigen::MatrixXd& T, const std::vector<double>& bounds,
                            std::mt19937& gen, double frac) {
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

Eigen::MatrixXd move(Group g, const Eigen::MatrixXd& x, const VectorField::Vector& v, double t) {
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

std::vector<double> row_major(const Eigen::MatrixXd& M) {
  std::vector<double> v;
  for (int r = 0; r < M.rows(); ++r)
    for (int c = 0; c < M.cols(); ++c) v.push_back(M(r, c));
  return v;
}

std::vector<double> bounds_of(const VectorField& f) {
  std::vector<double> b;
  for (int i = 0; i < f.position_dim(); ++i) b.push_back(f.chart_scale()(i));
  return b;
}

double rel_err(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).cwiseAbs().maxCoeff() / std::max(1.0, b.cwiseAbs().maxCoeff());
}

void add_chart_and_latent_tensors(FieldFile& f, int d, const std::vector<double>& bounds, double kappa,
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

void add_speed_factor(FieldFile& f, int d, const std::vector<int>& hidden, double lo, double hi,
                      unsigned seed, double scale) {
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

FieldFile with_tensor(FieldFile f, const std::string& name, RawTensor t) {
  f.tensors[name] = std::move(t);
  return f;
}

FieldFile without_tensor(FieldFile f, const std::string& name) {
  f.tensors.erase(name);
  return f;
}

FieldFile make_field(Spec spec) {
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
    W /= spectral_norm(W);  // spectral norm 1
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

VectorField field_for(Group g, unsigned seed, Spec spec) {
  spec.group = g;
  spec.seed = seed;
  return VectorField::from_bytes(make_field(spec).bytes());
}

BitFlips random_bit_flips(const std::string& bytes, int trials, unsigned seed) {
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
