// The field-file loader (cpp/src/field/loader.cpp): a file of each group loads with its sizes and target; every
// kind of bad file (truncations, bit flips, bad metadata, bad tensors, a missing file) -> its typed exception;
// the torch exporter's file is read.
#include <gtest/gtest.h>

#include <Eigen/Core>
#include <cmath>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "liesvf/errors.hpp"
#include "liesvf/field/vector_field.hpp"
#include "field_test_helpers.hpp"
#include "safetensors_writer.hpp"

using liesvf::FormatError;
using liesvf::Group;
using liesvf::kGroups;  // every group, in the order of the enum
using liesvf::ModelError;
using liesvf::VectorField;
using Vector = VectorField::Vector;
using namespace liesvf_test;  // field_test_helpers.hpp

TEST(VectorField, LoadsEveryGroup) {
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    Spec spec;
    spec.group = g;
    spec.hidden = {5, 7, 6};
    spec.steps = 3;
    const FieldFile file = make_field(spec);
    const VectorField f = VectorField::from_bytes(file.bytes());
    EXPECT_EQ(f.group(), g);
    EXPECT_EQ(f.dim(), tangent_dim(g));
    EXPECT_EQ(f.velocity_dim(), g == Group::S2 ? 3 : tangent_dim(g));
    EXPECT_EQ(f.steps(), 3);
    EXPECT_EQ(f.hidden(), (std::vector<int>{5, 7, 6}));
    EXPECT_NEAR(f.gamma(), 0.8, 1e-15);
    EXPECT_EQ(f.kappa(), 1.3);
    const int rows = g == Group::SO2 ? 2 : g == Group::SE3 ? 4 : 3;
    EXPECT_EQ(f.pose_rows(), rows);
    EXPECT_EQ(f.pose_cols(), g == Group::S2 ? 1 : rows);
    std::vector<double> t = row_major(f.target());
    liesvf_test::RawTensor want = file.tensors.at("target");
    EXPECT_EQ(liesvf_test::le_bytes_f64(t), want.bytes);
  }
}

// ---------------------------------------------------------------------------------------------------------------
// bad files

namespace {
FieldFile good_file(Group g = Group::SE3) {
  Spec s;
  s.group = g;
  s.hidden = {4};
  s.steps = 2;
  return make_field(s);
}
}  // namespace

TEST(VectorFieldFile, EveryTruncationIsRejected) {
  const std::string full = good_file(Group::SO2).bytes();
  ASSERT_NO_THROW(VectorField::from_bytes(full));
  for (std::size_t n = 0; n < full.size(); ++n)
    EXPECT_THROW(VectorField::from_bytes(full.substr(0, n)), FormatError) << n;
}

TEST(VectorFieldFile, RandomBitFlipsGiveTypedErrors) {
  const BitFlips r = random_bit_flips(good_file(Group::SO3).bytes(), 3000, 41);
  EXPECT_GT(r.rejected, 1000);
  EXPECT_GT(r.loaded, 0);  // flips in the low mantissa bits of weights stay valid
}

TEST(VectorFieldFile, BadMetadata) {
  const FieldFile good = good_file();
  ASSERT_NO_THROW(VectorField::from_bytes(good.bytes()));
  for (const char* key : {"format", "format_version", "group", "steps", "dt", "activation", "hidden", "bounds",
                          "gamma", "lipschitz_alpha"}) {
    FieldFile f = good;
    f.meta.erase(key);
    expect_load_error<ModelError>(f, std::string("missing ") + key);
  }
  auto with = [&](const std::string& k, const std::string& v) {
    FieldFile f = good;
    f.meta[k] = v;
    return f;
  };
  expect_load_error<ModelError>(with("format", "other"), "format", "liesvf-field");
  expect_load_error<ModelError>(with("format_version", "4"), "newer version", "newer");
  expect_load_error<ModelError>(with("format_version", "0"), "version 0");
  expect_load_error<ModelError>(with("format_version", "1.0"), "version not an integer");
  expect_load_error<ModelError>(with("group", "SE4"), "group");
  expect_load_error<ModelError>(with("group", "SO3"), "group contradicts the shapes");
  expect_load_error<ModelError>(with("steps", "0"), "steps 0");
  expect_load_error<ModelError>(with("steps", "3"), "dt != 1/steps");
  expect_load_error<ModelError>(with("steps", "two"), "steps text");
  expect_load_error<ModelError>(with("dt", "0.25"), "dt");
  expect_load_error<ModelError>(with("dt", "nan"), "dt nan");
  expect_load_error<ModelError>(with("activation", "relu"), "activation");
  expect_load_error<ModelError>(with("hidden", "5"), "hidden vs shapes");
  expect_load_error<ModelError>(with("hidden", "4,4"), "hidden: more layers than tensors");
  expect_load_error<ModelError>(with("hidden", "-4"), "negative width");
  expect_load_error<ModelError>(with("bounds", "0.5,0.7"), "two bounds for SE3");
  expect_load_error<ModelError>(with("bounds", "0.5,0.7,1.9"), "bounds vs chart_scale");
  expect_load_error<ModelError>(with("bounds", "0.5,0.7,-0.9"), "negative bound");
  expect_load_error<ModelError>(with("lipschitz_alpha", "2"), "L_alpha of SO3 for SE3");
  expect_load_error<ModelError>(with("gamma", "0.5"), "gamma vs psi_scale");
  FieldFile so3 = good_file(Group::SO3);
  so3.meta["bounds"] = "1.0";
  expect_load_error<ModelError>(so3, "bounds for a rotation group");
}

TEST(VectorFieldFile, BadTensors) {
  const FieldFile good = good_file();
  auto set = [&](const std::string& name, liesvf_test::RawTensor t) { return with_tensor(good, name, std::move(t)); };
  auto drop = [&](const std::string& name) { return without_tensor(good, name); };
  for (const char* name : {"psi.0.weight", "psi.0.bias", "psi.1.weight", "psi.1.bias", "target", "chart_scale",
                           "psi_scale", "kappa"})
    expect_load_error<ModelError>(drop(name), std::string("missing tensor ") + name, name);
  expect_load_error<ModelError>(set("extra", liesvf_test::f64({1}, {0})), "extra tensor", "unexpected");

  // A NaN weight, an inf bias.
  {
    FieldFile f = good;
    std::string& b = f.tensors["psi.1.weight"].bytes;
    const std::string nan = liesvf_test::le_bytes_f64({NAN});
    b.replace(8, 8, nan);
    expect_load_error<ModelError>(f, "NaN weight", "NaN");
    FieldFile g = good;
    g.tensors["psi.0.bias"].bytes.replace(0, 8, liesvf_test::le_bytes_f64({INFINITY}));
    expect_load_error<ModelError>(g, "inf bias", "NaN or inf");
  }
  // Spectral norm 2: the certificate fails.
  {
    FieldFile f = good;
    liesvf_test::RawTensor& w = f.tensors["psi.1.weight"];
    std::vector<double> v(w.bytes.size() / 8);
    std::memcpy(v.data(), w.bytes.data(), w.bytes.size());
    for (double& x : v) x *= 2;
    w.bytes = liesvf_test::le_bytes_f64(v);
    expect_load_error<ModelError>(f, "spectral norm 2", "sigma_max");
    for (double& x : v) x *= 0.5 * (1 + 1e-7);  // just over the tolerance
    w.bytes = liesvf_test::le_bytes_f64(v);
    expect_load_error<ModelError>(f, "spectral norm 1 + 1e-7", "sigma_max");
  }
  // psi_scale too large for the certificate (metadata gamma made consistent with it).
  {
    FieldFile f = good;
    const double dt = 0.5, L = 6.0;
    f.tensors["psi_scale"] = liesvf_test::f64({1}, {0.95 / (dt * L)});
    f.meta["gamma"] = num(0.95);
    expect_load_error<ModelError>(f, "gamma 0.95", "certificate");
    f.tensors["psi_scale"] = liesvf_test::f64({1}, {0.9 / (dt * L)});
    f.meta["gamma"] = num(0.9);
    EXPECT_NO_THROW(VectorField::from_bytes(f.bytes()));  // gamma_max itself is allowed
  }
  expect_load_error<ModelError>(set("psi_scale", liesvf_test::f64({1}, {0})), "psi_scale 0");
  expect_load_error<ModelError>(set("psi_scale", liesvf_test::f64({1}, {-0.1})), "psi_scale < 0");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({1}, {0})), "kappa 0");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({1}, {-1})), "kappa < 0");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({}, {1})), "kappa scalar shape");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({2}, {1, 1})), "kappa two values");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({6}, {1, 1, 1, 1, 1, 0})), "a zero latent rate",
                                "kappa");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({6}, {1, 1, NAN, 1, 1, 1})), "a NaN latent rate");
  expect_load_error<ModelError>(set("kappa", liesvf_test::f64({7}, std::vector<double>(7, 1.0))), "kappa [7]");
  EXPECT_NO_THROW(VectorField::from_bytes(set("kappa", liesvf_test::f64({6}, {1, 2, 3, 1, 1, 1})).bytes()));
  for (double v : {0.0, -1.0, double(NAN), double(INFINITY)})
    expect_load_error<ModelError>(set("latent_speed", liesvf_test::f64({1}, {v})), "bad latent_speed",
                                  "latent_speed");
  expect_load_error<ModelError>(set("latent_speed", liesvf_test::f64({2}, {1, 1})), "latent_speed shape");
  EXPECT_NO_THROW(VectorField::from_bytes(set("latent_speed", liesvf_test::f64({1}, {0.5})).bytes()));
  expect_load_error<ModelError>(set("psi.0.bias", liesvf_test::f64({3}, {0, 0, 0})), "bias shape");
  expect_load_error<ModelError>(set("psi.0.weight", liesvf_test::f64({4, 5}, std::vector<double>(20, 0.01))),
                                "weight in-dim");
  expect_load_error<ModelError>(set("psi.0.weight", liesvf_test::f64({24}, std::vector<double>(24, 0.01))),
                                "weight flattened");
  expect_load_error<ModelError>(set("chart_scale", liesvf_test::f64({6}, {0.5, 0.7, 0.9, kPi, kPi, 3.0})),
                                "chart_scale not pi", "chart_scale");
  expect_load_error<ModelError>(set("chart_scale", liesvf_test::f64({5}, {0.5, 0.7, 0.9, kPi, kPi})),
                                "chart_scale size");
  {
    FieldFile f = good;
    f.tensors["kappa"] = liesvf_test::RawTensor{"F32", {1}, liesvf_test::le_bytes_f32({1.0f})};
    expect_load_error<ModelError>(f, "F32 tensor", "F64");
    f.tensors["kappa"] = liesvf_test::RawTensor{"I64", {1}, std::string(8, '\0')};
    expect_load_error<FormatError>(f, "integer tensor");
  }
  // Targets that are not poses.
  {
    Eigen::Matrix4d T = Eigen::Matrix4d::Identity();
    T(0, 0) = 1.001;
    expect_load_error<ModelError>(set("target", liesvf_test::f64({4, 4}, row_major(T))), "non-orthonormal target",
                                  "target");
    T = Eigen::Matrix4d::Identity();
    T(3, 3) = 2;
    expect_load_error<ModelError>(set("target", liesvf_test::f64({4, 4}, row_major(T))), "bad bottom row");
    T = Eigen::Matrix4d::Identity();
    T(1, 1) = T(2, 2) = -1;
    T(0, 0) = -1;  // det -1
    expect_load_error<ModelError>(set("target", liesvf_test::f64({4, 4}, row_major(T))), "reflection");
    expect_load_error<ModelError>(set("target", liesvf_test::f64({3, 3}, row_major(Eigen::Matrix3d::Identity()))),
                                  "target shape");
    FieldFile s2 = good_file(Group::S2);
    s2.tensors["target"] = liesvf_test::f64({3}, {0, 0, 1.1});
    expect_load_error<ModelError>(s2, "non-unit S2 target");
    s2.tensors["target"] = liesvf_test::f64({3, 1}, {0, 0, 1});
    expect_load_error<ModelError>(s2, "S2 target as a column");
  }
}

TEST(VectorFieldFile, MissingFileIsIoError) {
  EXPECT_THROW(VectorField::load("/nonexistent/field.safetensors"), liesvf::IoError);
  EXPECT_THROW(VectorField::load(std::string(LIESVF_TEST_DATA_DIR) + "/fields/tiny.safetensors"), ModelError);
}

TEST(VectorFieldFile, ReadsTheTorchExporter) {
  // Written by liesvf.models.StableVectorField.export (tests/data/fields/make_fixtures.py), with extra metadata
  // keys (config, gamma_max) the reader must tolerate.
  const VectorField f = VectorField::load(std::string(LIESVF_TEST_DATA_DIR) + "/fields/exported_se3.safetensors");
  EXPECT_EQ(f.group(), Group::SE3);
  EXPECT_EQ(f.steps(), 5);
  EXPECT_EQ(f.hidden(), (std::vector<int>{8, 8}));
  Eigen::Matrix4d H = Eigen::Matrix4d::Identity();
  H.topLeftCorner<3, 3>() << 0, -1, 0, 1, 0, 0, 0, 0, 1;
  H.block<3, 1>(0, 3) << 0.4, -0.2, 0.3;
  EXPECT_EQ(Eigen::MatrixXd(H), f.target());
  const double want_scale[] = {0.5, 0.6, 0.7, kPi, kPi, kPi};
  for (int i = 0; i < 6; ++i) EXPECT_EQ(f.chart_scale()(i), want_scale[i]);
  EXPECT_NEAR(f.gamma(), 0.9 / (1 + std::exp(-1.5)), 1e-15);
  EXPECT_NEAR(f.kappa(), std::exp(0.2), 1e-15);
  VectorField::Workspace ws(f);
  EXPECT_EQ(f.flow(ws, Vector::Zero(6)), Vector::Zero(6));
  std::mt19937 gen(43);
  for (int trial = 0; trial < 10; ++trial) {
    const Eigen::MatrixXd x = random_pose(Group::SE3, f.target(), bounds_of(f), gen);
    const Vector v = f.velocity(ws, x);
    const double h = 1e-6;
    const Eigen::VectorXd ydot =
        (f.latent(ws, move(Group::SE3, x, v, h)) - f.latent(ws, move(Group::SE3, x, v, -h))) / (2 * h);
    const Eigen::VectorXd want = -f.kappa() * f.latent(ws, x);
    EXPECT_LE((ydot - want).norm(), 1e-6 * want.norm());
  }
}
