// Over 500 lines: one corruption table per entry point (files, URDFs, states, targets), each entry a case; the
// cases share the valid exports they corrupt.
// Bad input at every entry point (the reliability issue; docs/reliability.md), filling the gaps left by the
// per-module tests: every tensor and metadata key of a valid exported file of each group corrupted in every
// structural way, header-length fields, paths that are not regular files (a FIFO or /dev/zero must not block),
// hostile URDFs (cycles, self loops, missing links, an axis whose norm overflows, deep XML nesting), controller
// targets / times / states that are not valid, and a learned field whose output overflows reaching the controller
// as a fault with a zero command.
//
// Contract (cpp/include/liesvf/errors.hpp): a typed liesvf::Error, never a crash, a hang or another exception.
// What was found and fixed is listed in docs/reliability.md.
// Over 500 lines: one sweep over every layer's entry points (kept whole: its helpers serve all of them).
#include <gtest/gtest.h>

#include <sys/stat.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "liesvf/control/controller.hpp"
#include "liesvf/control/robot.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/safetensors.hpp"
#include "liesvf/field/task_adapters.hpp"
#include "liesvf/field/vector_field.hpp"
#include "safetensors_writer.hpp"

namespace {

using liesvf::DomainError;
using liesvf::FormatError;
using liesvf::IoError;
using liesvf::ModelError;
using liesvf::Robot;
using liesvf::VectorField;
using nlohmann::json;

const std::string kSrc = LIESVF_SOURCE_DIR;
const std::string kUrdfData = std::string(LIESVF_TEST_DATA_DIR) + "/urdf/";
const char* const kGroups[] = {"SO2", "SO3", "SE2", "SE3", "S2"};
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

std::string read_file(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

// Valid files written by the torch exporter (the fuzzer's seeds, tests/fuzz/make_corpus.py): per group an Euler
// file and a spline file.
const char* const kFlows[] = {"euler", "spline"};
std::string exported(const std::string& group, const std::string& flow = "euler") {
  return read_file(kSrc + "/tests/fuzz/corpus/field_" + (flow == "spline" ? "spline_" : "") + group + ".safetensors");
}

// The file split into its parts, read independently of the library: header JSON and data buffer.
struct Parts {
  json header;
  std::string buffer;
};

Parts split(const std::string& bytes) {
  std::uint64_t n = 0;
  for (int i = 7; i >= 0; --i) n = (n << 8) | static_cast<unsigned char>(bytes[static_cast<std::size_t>(i)]);
  return Parts{json::parse(bytes.substr(8, n)), bytes.substr(8 + n)};
}

std::string join(const Parts& p) { return liesvf_test::frame(p.header.dump(), p.buffer); }

std::string with_header_length(std::string bytes, std::uint64_t n) {
  for (int b = 0; b < 8; ++b) bytes[static_cast<std::size_t>(b)] = static_cast<char>((n >> (8 * b)) & 0xff);
  return bytes;
}

// Loading must fail with exactly E.
template <typename E>
void expect_rejected(const std::string& bytes, const std::string& why) {
  try {
    const VectorField f = VectorField::from_bytes(bytes);
    ADD_FAILURE() << why << ": loaded";
  } catch (const E&) {
  } catch (const liesvf::Error& e) {
    ADD_FAILURE() << why << ": wrong liesvf error type: " << e.what();
  } catch (const std::exception& e) {
    ADD_FAILURE() << why << ": not a liesvf::Error: " << e.what();
  }
}
// Runs body in a forked child under a deadline (SIGALRM) so that a hang fails the test instead of the suite.
// Returns the child's exit status, or -signal (-SIGALRM: the deadline passed).
int in_child(const std::function<int()>& body, unsigned seconds) {
  std::fflush(nullptr);
  const pid_t pid = fork();
  if (pid < 0) return -1000;
  if (pid == 0) {
    alarm(seconds);
    int rc = 97;
    try {
      rc = body();
    } catch (...) {
      rc = 98;
    }
    std::_Exit(rc);  // no atexit handlers, no gtest teardown in the child
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
  }
  return WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
}

// 0: threw E; 1: loaded; 2: threw something else.
template <typename E>
int urdf_outcome(const std::function<Robot()>& make) {
  try {
    (void)make();
    return 1;
  } catch (const E&) {
    return 0;
  } catch (...) {
    return 2;
  }
}

}  // namespace

// ---- weight files -------------------------------------------------------------------------------------------

TEST(BadWeightFile, TheExportedFilesOfEveryGroupLoad) {
  for (const char* flow : kFlows)
  for (const char* g : kGroups) {
    SCOPED_TRACE(std::string(flow) + " " + g);
    const VectorField f = VectorField::from_bytes(exported(g, flow));
    EXPECT_STREQ(liesvf::group_name(f.group()), g);
    EXPECT_EQ(f.flow_type(), std::string(flow) == "spline" ? liesvf::FlowType::Spline : liesvf::FlowType::Euler);
    VectorField::Workspace ws(f);
    // The latent is measured from y* = D F(0) (0 for Euler), so the velocity at the goal is exactly zero.
    EXPECT_EQ(f.velocity(ws, f.target()).norm(), 0.0);
    EXPECT_EQ(f.latent(ws, f.target()).norm(), 0.0);
  }
}

TEST(BadWeightFile, EveryTensorEntryCorruptedStructurally) {
  for (const char* flow : kFlows)
  for (const char* g : kGroups) {
    SCOPED_TRACE(std::string(flow) + " " + g);
    const std::string good = exported(g, flow);
    const Parts p = split(good);
    ASSERT_EQ(join(p).substr(8 + p.header.dump().size()), p.buffer);
    ASSERT_NO_THROW(VectorField::from_bytes(join(p)));  // re-serialising the header keeps it valid
    for (auto it = p.header.begin(); it != p.header.end(); ++it) {
      const std::string name = it.key();
      if (name == "__metadata__") continue;
      SCOPED_TRACE(name);
      auto edit = [&](const std::function<void(json&)>& fn) {
        Parts q = p;
        fn(q.header[name]);
        return join(q);
      };
      const std::uint64_t b = (*it)["data_offsets"][0], e = (*it)["data_offsets"][1];
      // dtypes: a different element size, unsupported, misspelt, not a string.
      for (const json& dt : {json("F32"), json("F16"), json("BF16"), json("I64"), json("U8"), json("f64"),
                             json("F64 "), json(""), json(64), json(nullptr)})
        expect_rejected<FormatError>(edit([&](json& t) { t["dtype"] = dt; }), "dtype " + dt.dump());
      // shapes: more or fewer elements than bytes, negative / float / string dimensions, not an array.
      expect_rejected<FormatError>(edit([](json& t) { t["shape"].push_back(2); }), "shape x2");
      expect_rejected<FormatError>(edit([](json& t) { t["shape"].insert(t["shape"].begin(), 0); }), "shape x0");
      expect_rejected<FormatError>(edit([](json& t) { t["shape"].push_back(-1); }), "negative dimension");
      expect_rejected<FormatError>(edit([](json& t) { t["shape"].push_back(1.0); }), "float dimension");
      expect_rejected<FormatError>(edit([](json& t) { t["shape"].push_back("1"); }), "string dimension");
      expect_rejected<FormatError>(edit([](json& t) { t["shape"] = 3; }), "shape not an array");
      expect_rejected<FormatError>(edit([](json& t) { t["shape"] = {std::numeric_limits<std::uint64_t>::max()}; }),
                                   "2^64-1 elements");
      // Same number of elements, wrong rank: parses, but is not the model's tensor.
      expect_rejected<ModelError>(edit([](json& t) { t["shape"].push_back(1); }), "shape x1 (rank + 1)");
      // offsets: past the end, overlapping, reversed, malformed.
      expect_rejected<FormatError>(edit([&](json& t) { t["data_offsets"] = {b, e + 8}; }), "end + 8");
      expect_rejected<FormatError>(edit([&](json& t) { t["data_offsets"] = {b + 8, e + 8}; }), "shifted by 8");
      if (b >= 8) expect_rejected<FormatError>(edit([&](json& t) { t["data_offsets"] = {b - 8, e - 8}; }), "overlap");
      expect_rejected<FormatError>(edit([&](json& t) { t["data_offsets"] = {e, b}; }), "reversed");
      expect_rejected<FormatError>(edit([&](json& t) { t["data_offsets"] = {b}; }), "one offset");
      expect_rejected<FormatError>(edit([&](json& t) { t["data_offsets"] = {b, e, e}; }), "three offsets");
      expect_rejected<FormatError>(edit([&](json& t) { t["data_offsets"] = {-1, e}; }), "negative offset");
      expect_rejected<FormatError>(
          edit([&](json& t) { t["data_offsets"] = {b, std::numeric_limits<std::uint64_t>::max()}; }), "end 2^64-1");
      expect_rejected<FormatError>(edit([&](json& t) { t["data_offsets"] = {b, std::to_string(e)}; }), "string end");
      expect_rejected<FormatError>(edit([&](json& t) { t["extra"] = 1; }), "unknown entry field");
      expect_rejected<FormatError>(edit([&](json& t) { t.erase("dtype"); }), "no dtype");
      expect_rejected<FormatError>(edit([&](json& t) { t = "x"; }), "entry not an object");
      {  // the entry gone (its bytes stay): a gap in the buffer
        Parts q = p;
        q.header.erase(name);
        expect_rejected<FormatError>(join(q), "entry removed");
      }
      {  // the entry renamed: well-formed, but the model misses a tensor and has an unknown one
        Parts q = p;
        q.header[name + "_renamed"] = q.header[name];
        q.header.erase(name);
        expect_rejected<ModelError>(join(q), "entry renamed");
      }
      // non-finite values in the first and the last element
      for (double bad : {kNaN, kInf, -kInf}) {
        for (std::uint64_t at : {b, e - 8}) {
          Parts q = p;
          q.buffer.replace(at, 8, liesvf_test::le_bytes_f64({bad}));
          expect_rejected<ModelError>(join(q), "value " + std::to_string(bad) + " at byte " + std::to_string(at));
        }
      }
    }
  }
}

TEST(BadWeightFile, EveryMetadataKeyMissingEmptyOrContradictory) {
  const std::vector<std::string> numeric = {"format_version", "steps", "dt", "gamma", "lipschitz_alpha"};
  for (const char* g : kGroups) {
    SCOPED_TRACE(g);
    const bool se = g[0] == 'S' && g[1] == 'E';
    const Parts p = split(exported(g));
    auto with = [&](const std::string& key, const json& value) {
      Parts q = p;
      if (value.is_null()) {
        q.header["__metadata__"].erase(key);
      } else {
        q.header["__metadata__"][key] = value;
      }
      return join(q);
    };
    std::vector<std::string> required = {"format", "format_version", "group", "steps", "dt", "activation", "hidden",
                                         "gamma", "lipschitz_alpha"};
    if (se) required.push_back("bounds");  // "bounds" is empty (and may be absent) for the rotation groups
    for (const std::string& key : required) {
      expect_rejected<ModelError>(with(key, nullptr), "missing " + key);
      expect_rejected<ModelError>(with(key, ""), "empty " + key);
      expect_rejected<ModelError>(with(key, "\x01garbage"), "garbage " + key);
      expect_rejected<FormatError>(with(key, 1), key + " as a JSON number");  // safetensors: strings only
    }
    for (const std::string& key : numeric)
      for (const char* v : {"nan", "inf", "-inf", "-1", "1e999", "0x10", "1 2"})
        expect_rejected<ModelError>(with(key, v), key + " = " + v);
    // A newer (or absurd) format version is refused by name.
    for (const char* v : {"4", "10", "2147483648", "99999999999999999999"}) {
      try {
        (void)VectorField::from_bytes(with("format_version", v));
        ADD_FAILURE() << "format_version " << v << " loaded";
      } catch (const ModelError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find("format_version"), std::string::npos) << what;
      }
    }
    // The group contradicted by every other group name (shapes, bounds or L_alpha no longer agree).
    for (const char* other : kGroups)
      if (std::string(other) != g) expect_rejected<ModelError>(with("group", other), std::string("group ") + other);
    expect_rejected<ModelError>(with("hidden", "3,3"), "hidden: one layer too many");
    expect_rejected<ModelError>(with("hidden", "4"), "hidden: wrong width");
    expect_rejected<ModelError>(with("steps", "3"), "steps contradict dt");
    expect_rejected<FormatError>(
        [&] {
          Parts q = p;
          q.header["__metadata__"] = json::array({"format"});
          return join(q);
        }(),
        "__metadata__ not an object");
    // Unknown extra keys are tolerated (newer writers add them; incompatible changes bump format_version).
    EXPECT_NO_THROW(VectorField::from_bytes(with("written_by_a_newer_tool", "yes")));
  }
}

TEST(BadWeightFile, EverySplineMetadataKeyMissingEmptyOrContradictory) {
  for (const char* g : kGroups) {
    SCOPED_TRACE(g);
    const bool se = g[0] == 'S' && g[1] == 'E';
    const Parts p = split(exported(g, "spline"));
    auto with = [&](const std::string& key, const json& value) {
      Parts q = p;
      if (value.is_null()) {
        q.header["__metadata__"].erase(key);
      } else {
        q.header["__metadata__"][key] = value;
      }
      return join(q);
    };
    std::vector<std::string> required = {"format", "format_version", "flow", "group", "activation", "flow_layers",
                                         "spline_bins", "spline_log_slope", "conditioner_lipschitz",
                                         "bound_slope_min", "bound_slope_max", "bound_det_min", "bound_det_max",
                                         "bound_sigma_min", "bound_sigma_max", "hidden"};
    if (se) required.push_back("bounds");
    for (const std::string& key : required) {
      expect_rejected<ModelError>(with(key, nullptr), "missing " + key);
      expect_rejected<ModelError>(with(key, "\x01garbage"), "garbage " + key);
      expect_rejected<FormatError>(with(key, 1), key + " as a JSON number");
      if (key != "hidden" || std::string(g) != "SO2")  // SO2 has no conditioner: its hidden is empty
        expect_rejected<ModelError>(with(key, ""), "empty " + key);
    }
    for (const char* key : {"flow_layers", "spline_bins", "spline_log_slope", "conditioner_lipschitz",
                            "bound_slope_max", "bound_sigma_min"})
      for (const char* v : {"nan", "-inf", "-1", "1e999", "0x10", "1 2"})
        expect_rejected<ModelError>(with(key, v), std::string(key) + " = " + v);
    // a spline file says format_version 2 or 3 (and nothing newer)
    for (const char* v : {"1", "4"}) expect_rejected<ModelError>(with("format_version", v), v);
    for (const char* other : kGroups)
      if (std::string(other) != g) expect_rejected<ModelError>(with("group", other), std::string("group ") + other);
    expect_rejected<ModelError>(with("flow", "euler"), "spline tensors as an Euler file");
    expect_rejected<ModelError>(with("flow", "Spline"), "flow misspelt");
    expect_rejected<ModelError>(with("spline_log_slope", "0.6"), "E contradicts the certificate");
    if (std::string(g) != "SO2")  // (SO2 has no conditioner: its certificate does not depend on L_c)
      expect_rejected<ModelError>(with("conditioner_lipschitz", "2.5"), "L_c contradicts the certificate");
    EXPECT_NO_THROW(VectorField::from_bytes(with("written_by_a_newer_tool", "yes")));
  }
}

TEST(BadWeightFile, EveryWrongHeaderLength) {
  for (const char* flow : kFlows)
  for (const char* g : kGroups) {
    SCOPED_TRACE(std::string(flow) + " " + g);
    const std::string good = exported(g, flow);
    std::uint64_t n = 0;
    for (int i = 7; i >= 0; --i) n = (n << 8) | static_cast<unsigned char>(good[static_cast<std::size_t>(i)]);
    const std::uint64_t size = good.size();
    for (std::uint64_t v : {std::uint64_t{0}, std::uint64_t{1}, std::uint64_t{2}, n - 1, n + 1, n + 8, size - 8,
                            size - 7, size, std::uint64_t{1} << 31, std::uint64_t{1} << 32, (std::uint64_t{1} << 53) + 1,
                            std::uint64_t{1} << 63, std::numeric_limits<std::uint64_t>::max(),
                            liesvf::kSafetensorsMaxHeader, liesvf::kSafetensorsMaxHeader + 1})
      expect_rejected<FormatError>(with_header_length(good, v), "header length " + std::to_string(v));
  }
}

TEST(BadWeightFile, EveryTruncationAndAppendedBytes) {
  for (const char* flow : kFlows)
  for (const char* g : kGroups) {
    SCOPED_TRACE(std::string(flow) + " " + g);
    const std::string good = exported(g, flow);
    for (std::size_t n = 0; n < good.size(); ++n) expect_rejected<FormatError>(good.substr(0, n), "truncated");
    for (const std::string& tail : {std::string(1, '\0'), std::string(7, 'x'), std::string(8, '\0')})
      expect_rejected<FormatError>(good + tail, "appended bytes");
  }
}

TEST(BadWeightFile, HugeClaimedHeaderOnDiskIsRejectedWithoutReadingIt) {
  // A 1 kB file that claims a 99 MB header: rejected from the length field alone.
  const std::string path = (std::filesystem::temp_directory_path() / "liesvf_bad_input_big_header.safetensors").string();
  {
    std::ofstream f(path, std::ios::binary);
    f << with_header_length(exported("SO3"), 99ull * 1000 * 1000);
  }
  EXPECT_THROW(VectorField::load(path), FormatError);
  EXPECT_THROW(liesvf::SafeTensors::load(path), FormatError);
  std::filesystem::remove(path);
}

TEST(BadWeightFile, PathsThatAreNotRegularFilesNeverBlock) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / ("liesvf_bad_input_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const std::string fifo = (dir / "field.safetensors").string();
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  // Opening a FIFO for reading blocks until a writer appears: the loader must refuse it before opening.
  for (const std::string& path : {fifo, std::string("/dev/zero"), std::string("/dev/null"), dir.string(), std::string()}) {
    SCOPED_TRACE(path);
    const int rc = in_child(
        [&] {
          try {
            (void)VectorField::load(path);
            return 1;
          } catch (const IoError&) {
            return 0;
          }
        },
        10);
    EXPECT_EQ(rc, 0) << "0: IoError, 1: loaded, 98: other exception, -14: hung (SIGALRM)";
  }
  std::filesystem::remove_all(dir);
}

// ---- learned fields: no silent NaN --------------------------------------------------------------------------

namespace {
std::string se3_with_kappa(double kappa) {
  Parts p = split(exported("SE3"));
  const std::uint64_t b = p.header["kappa"]["data_offsets"][0];
  p.buffer.replace(b, 8, liesvf_test::le_bytes_f64({kappa}));
  return join(p);
}
}  // namespace

// A finite kappa near DBL_MAX is refused at load (kappa <= 1e6); velocity() never returns inf / NaN.
TEST(BadWeightFile, OverflowingKappaIsRefusedOrNeverGivesANonFiniteVelocity) {
  VectorField f = VectorField::from_bytes(se3_with_kappa(1.0));
  try {
    f = VectorField::from_bytes(se3_with_kappa(std::numeric_limits<double>::max()));
  } catch (const ModelError&) {
    return;  // refused at load time: fine
  }
  VectorField::Workspace ws(f);
  Eigen::Matrix4d H = Eigen::Matrix4d::Identity();
  H(0, 3) = 2.0;  // outside the box: z_dot = -kappa z
  try {
    EXPECT_TRUE(f.velocity(ws, H).allFinite());
  } catch (const DomainError&) {
  }
}

// A valid (finite, rigid) pose with a translation near DBL_MAX: DomainError, never a silent NaN.
TEST(VectorFieldInput, FarAwayValidPoseNeverGivesANonFiniteVelocity) {
  // bounds 0.5, 0.6, 0.7 m: u = z / bound overflows for the largest translations
  const VectorField f = VectorField::load(std::string(LIESVF_TEST_DATA_DIR) + "/fields/exported_se3.safetensors");
  VectorField::Workspace ws(f);
  for (double x : {1e200, 1e307, 1.7e308}) {
    Eigen::Matrix4d H = Eigen::Matrix4d::Identity();
    H(0, 3) = x;
    try {
      EXPECT_TRUE(f.velocity(ws, H).allFinite()) << x;
    } catch (const DomainError&) {
    }
    const Eigen::Matrix<double, 4, 4, Eigen::RowMajor> Hr = H;  // evaluate() takes row-major poses
    double out[6];
    try {
      f.evaluate(Hr.data(), 1, out, 1);
      for (double v : out) EXPECT_TRUE(std::isfinite(v)) << x;
    } catch (const DomainError&) {
    }
  }
}

TEST(VectorFieldInput, PosesThatAreNotPosesForEveryGroup) {
  for (const char* g : kGroups) {
    SCOPED_TRACE(g);
    const VectorField f = VectorField::from_bytes(exported(g));
    VectorField::Workspace ws(f);
    const Eigen::MatrixXd T = f.target();
    for (Eigen::Index k = 0; k < T.size(); ++k) {
      for (double bad : {kNaN, kInf, -kInf}) {
        Eigen::MatrixXd x = T;
        x(k) = bad;
        EXPECT_THROW(f.velocity(ws, x), DomainError);
        EXPECT_THROW(f.velocity(ws, T, x), DomainError);  // as the goal
        VectorField::Vector out;
        EXPECT_FALSE(f.try_velocity(ws, x, T, out));
      }
      const bool translation = T.cols() > 1 && T.rows() > 2 && k / T.rows() == T.cols() - 1 && k % T.rows() != T.rows() - 1;
      if (translation) continue;  // any translation is a valid pose
      Eigen::MatrixXd off = T;
      off(k) += 1e-2;  // not orthonormal / not unit / bad homogeneous row (every other entry matters)
      EXPECT_THROW(f.velocity(ws, off), DomainError) << "entry " << k;
    }
    EXPECT_THROW(f.velocity(ws, Eigen::MatrixXd::Identity(T.rows() + 1, T.cols() + 1)), liesvf::ShapeError);
    EXPECT_THROW(f.velocity(ws, Eigen::MatrixXd(0, 0)), liesvf::ShapeError);
    EXPECT_THROW(f.chart_velocity(ws, Eigen::VectorXd::Constant(f.dim(), kNaN)), DomainError);
    EXPECT_THROW(f.flow(ws, Eigen::VectorXd::Constant(f.dim(), kInf)), DomainError);
  }
}

// ---- URDFs --------------------------------------------------------------------------------------------------

TEST(BadUrdf, BrokenTreesAreFormatErrors) {
  EXPECT_THROW(Robot::from_urdf_file(kUrdfData + "bad_cycle_no_root.urdf", "a", "b"), FormatError);
  EXPECT_THROW(Robot::from_urdf_file(kUrdfData + "bad_missing_link.urdf", "base", "l1"), FormatError);
  const std::string lim = R"(<limit lower="-1" upper="1" velocity="1" effort="1"/>)";
  auto joint = [&](const std::string& n, const std::string& p, const std::string& c, const std::string& extra = "") {
    return "<joint name='" + n + "' type='revolute'><parent link='" + p + "'/><child link='" + c +
           "'/><axis xyz='0 0 1'/>" + extra + "</joint>";
  };
  auto robot = [](const std::string& body) { return "<robot name='r'>" + body + "</robot>"; };
  const std::string links = "<link name='r'/><link name='a'/>";
  for (const std::string& xml : {
           robot("<link name='r'/><link name='a'/><link name='a'/>" + joint("j", "r", "a", lim)),  // duplicate link
           robot("<link name='r'/><link name='a'/><link name='b'/>" + joint("j", "r", "a", lim) +
                 joint("j", "a", "b", lim)),                                                     // duplicate joint
           robot("<link name='r'/><link name='s'/><link name='a'/>" + joint("j", "r", "a", lim)),  // two roots
           robot(links + joint("j", "ghost", "a", lim)),                                           // missing parent
           robot(links + joint("j", "r", "a", R"(<limit lower="-inf" upper="1" velocity="1" effort="1"/>)")),
           robot(links + joint("j", "r", "a", R"(<limit lower="-1e400" upper="1" velocity="1" effort="1"/>)")),
           robot(links + joint("j", "r", "a", R"(<limit lower="-1" upper="1" velocity="nan" effort="1"/>)")),
           robot(links + "<joint name='j' type='revolute'><parent link='r'/><child link='a'/><axis xyz='nan 0 1'/>" +
                 lim + "</joint>"),
           robot(links + "<joint name='j' type='revolute'><parent link='r'/><child link='a'/><axis xyz='0 1'/>" + lim +
                 "</joint>"),
           robot(links + joint("j", "r", "a", lim + "<origin xyz='nan 0 0'/>")),
           robot(links + joint("j", "r", "a", lim + "<origin rpy='0 inf 0'/>")),
           robot(links + "<joint name='j'><parent link='r'/><child link='a'/></joint>"),  // no type
           std::string("\x00\xff\xfe<robot>", 9),
           std::string("<?xml version='1.0'?><!DOCTYPE r [<!ENTITY a 'aaaaaaaaaa'><!ENTITY b '&a;&a;&a;&a;&a;'>]>"
                       "<robot name='&b;'><link name='r'/></robot>"),
       }) {
    SCOPED_TRACE(xml);
    EXPECT_THROW(Robot::from_urdf_string(xml, "r", "a"), FormatError);
  }
  // A subnormal axis normalises to garbage: refused like a zero axis.
  EXPECT_THROW(Robot::from_urdf_string(robot(links + "<joint name='j' type='revolute'><parent link='r'/><child "
                                                     "link='a'/><axis xyz='1e-320 0 0'/>" + lim + "</joint>"),
                                       "r", "a"),
               ModelError);
}

// urdfdom accepts a link with two parent joints (a cycle) and a joint that is its own parent; the
// chain walk (cpp/src/robot.cpp) stops after more steps than there are joints and refuses the model.
TEST(BadUrdf, CyclesAreRefusedNotWalkedForever) {
  for (const auto& ft : {std::pair<std::string, std::string>{"bad_cycle.urdf", "l2"}, {"bad_self_loop.urdf", "l1"}}) {
    SCOPED_TRACE(ft.first);
    const int rc = in_child(
        [&] {
          return urdf_outcome<liesvf::Error>([&] { return Robot::from_urdf_file(kUrdfData + ft.first, "base", ft.second); });
        },
        3);
    EXPECT_EQ(rc, 0) << "0: a liesvf::Error, 1: loaded, 2: other exception, -14: hung (SIGALRM)";
  }
}

// Axis "1e300 1e300 0" is finite; its norm must not overflow (stableNorm), so it is normalised correctly.
TEST(BadUrdf, AnAxisWhoseNormOverflowsIsNormalisedOrRefused) {
  try {
    const Robot r = Robot::from_urdf_file(kUrdfData + "bad_huge_axis.urdf", "base", "tip");
    const Eigen::VectorXd q = Eigen::VectorXd::Constant(1, 0.5);
    const Eigen::Matrix3d R = r.fk(q).topLeftCorner<3, 3>();
    EXPECT_LT((R.transpose() * R - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_NEAR(r.jacobian(q).col(0).tail<3>().norm(), 1.0, 1e-12);
  } catch (const ModelError&) {
  }
}

// urdf::parseURDF's time grows quadratically with the XML nesting depth (10^4 levels: ~2 s, 3x10^4: ~40 s), so the
// depth is bounded before parsing: a deep file is a FormatError at once; a URDF with ordinary nesting, comments and
// '>' inside attribute values still loads.
TEST(BadUrdf, DeepXmlNestingIsRefusedQuickly) {
  auto robot_with_nesting = [](int depth, const std::string& extra = "") {
    std::string xml = "<?xml version='1.0'?><!-- a <comment> --><robot name='r'><link name='r'/><link name='a'>";
    for (int i = 0; i < depth; ++i) xml += "<x k='a>b'>";
    for (int i = 0; i < depth; ++i) xml += "</x>";
    return xml + "</link>" + extra +
           "<joint name='j' type='revolute'><parent link='r'/><child link='a'/><axis xyz='0 0 1'/>"
           "<limit lower='-1' upper='1' velocity='1' effort='1'/></joint></robot>";
  };
  for (int depth : {50000, 129}) {
    const std::string xml = robot_with_nesting(depth);
    const int rc = in_child([&] { return urdf_outcome<FormatError>([&] { return Robot::from_urdf_string(xml, "r", "a"); }); }, 5);
    EXPECT_EQ(rc, 0) << "depth " << depth << ": 0: FormatError, 1: loaded, 2: other exception, -14: took over 5 s";
  }
  EXPECT_EQ(Robot::from_urdf_string(robot_with_nesting(120, "<![CDATA[ <<< ]]>"), "r", "a").dof(), 1);
}

// ---- controller -------------------------------------------------------------------------------------------

namespace {
Robot kuka() { return Robot::from_urdf_file(kSrc + "/urdf/kuka_lwr4.urdf", "world", "R_endeffector_link"); }
Eigen::VectorXd kuka_q() { return (Eigen::VectorXd(7) << 0.3, 0.6, -0.2, -1.2, 0.4, 0.7, 0.1).finished(); }
}  // namespace

TEST(BadControllerInput, TargetsThatAreNotRigidAreRefusedAndTheOldTargetStays) {
  const Robot r = kuka();
  const VectorField f = VectorField::from_bytes(exported("SE3"));
  liesvf::VelocityController c(r, liesvf::make_task_field(f));
  Eigen::VectorXd q = kuka_q();
  Eigen::Matrix4d H = r.fk(q);
  H(0, 3) += 0.1;
  c.set_target(H, 0.0);
  ASSERT_TRUE(c.update(q, 0.0));
  ASSERT_EQ(c.target(), H);
  std::vector<Eigen::Matrix4d> bad;
  for (int k = 0; k < 16; ++k)
    for (double v : {kNaN, kInf, -kInf}) {
      Eigen::Matrix4d B = H;
      B(k) = v;
      bad.push_back(B);
    }
  for (int k = 0; k < 16; ++k) {
    Eigen::Matrix4d B = H;
    B(k) += 1e-3;  // the rotation block, the bottom row: every entry but the translation matters
    if (k / 4 != 3 || k % 4 == 3) bad.push_back(B);
  }
  bad.push_back(2.0 * H);
  bad.push_back(Eigen::Matrix4d::Zero());
  Eigen::Matrix4d mirror = H;
  mirror.col(2).head<3>() *= -1;  // orthogonal, det -1
  bad.push_back(mirror);
  for (const Eigen::Matrix4d& B : bad) {
    EXPECT_THROW(c.set_target(B, 0.0), DomainError) << B;
    ASSERT_TRUE(c.update(q, 0.0));
    EXPECT_EQ(c.target(), H);  // the rejected target never reached the loop
  }
  for (double stamp : {kNaN, kInf, -kInf}) EXPECT_THROW(c.set_target(H, stamp), DomainError);
}

TEST(BadControllerInput, BadStatesAndTimesGiveAFaultAndAZeroCommand) {
  const Robot r = kuka();
  const VectorField f = VectorField::from_bytes(exported("SE3"));
  liesvf::VelocityController c(r, liesvf::make_task_field(f));
  const Eigen::VectorXd q = kuka_q();
  Eigen::Matrix4d H = r.fk(q);
  H(1, 3) += 0.1;
  c.set_target(H, 0.0);
  auto expect_fault = [&](bool ok, liesvf::Fault want, const std::string& why) {
    EXPECT_FALSE(ok) << why;
    EXPECT_EQ(c.fault(), want) << why;
    EXPECT_EQ(c.command().size(), 7) << why;
    EXPECT_EQ(c.command().norm(), 0.0) << why;
    c.clear_fault();
    ASSERT_TRUE(c.update(q, 0.0)) << why;  // recovers
    EXPECT_GT(c.command().norm(), 0.0) << why;
  };
  for (int i = 0; i < 7; ++i)
    for (double v : {kNaN, kInf, -kInf}) {
      Eigen::VectorXd qb = q;
      qb(i) = v;
      expect_fault(c.update(qb, 0.0), liesvf::Fault::StateNotFinite, "q(" + std::to_string(i) + ") non-finite");
    }
  for (int n : {0, 1, 6, 8, 16, 17}) expect_fault(c.update(Eigen::VectorXd::Zero(n), 0.0), liesvf::Fault::StateSize, "size");
  for (double t : {kNaN, kInf, -kInf}) {
    expect_fault(c.update(q, t), liesvf::Fault::TimeInvalid, "now non-finite");
    expect_fault(c.update(q, 0.0, t), liesvf::Fault::TimeInvalid, "state stamp non-finite");
  }
}

TEST(BadControllerInput, ALearnedFieldThatOverflowsGivesFieldFailedAndAZeroCommand) {
  const Robot r = kuka();
  const Eigen::VectorXd q = kuka_q();
  Eigen::Matrix4d H = r.fk(q);
  // kappa is bounded at load (<= 1e6), so overflow needs a target absurdly far away: z_dot = -kappa z = inf.
  for (double kappa : {1.0, 1e6}) {
    H(0, 3) = kappa == 1.0 ? r.fk(q)(0, 3) + 2.0 : 1e303;
    SCOPED_TRACE(kappa);
    const VectorField f = VectorField::from_bytes(se3_with_kappa(kappa));
    liesvf::VelocityController c(r, liesvf::make_task_field(f));
    c.set_target(H, 0.0);
    const bool ok = c.update(q, 0.0);
    EXPECT_TRUE(c.command().allFinite());
    if (kappa == 1.0) {
      EXPECT_TRUE(ok);
      EXPECT_GT(c.command().norm(), 0.0);
    } else {
      EXPECT_FALSE(ok);
      EXPECT_EQ(c.fault(), liesvf::Fault::FieldFailed);
      EXPECT_EQ(c.command().norm(), 0.0);
    }
  }
}
