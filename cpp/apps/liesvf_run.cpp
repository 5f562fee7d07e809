// liesvf_run: a task-space field driving a URDF arm through the velocity controller, in simulation, paced in
// real time by RateLoop (default) or as fast as possible (--fast). Writes a CSV log and prints a summary.
//
//   liesvf_run --urdf urdf/kuka_lwr4.urdf --base world --tip R_endeffector_link
//              --target-q 0.3,0.6,-0.2,-1.2,0.4,0.7,0.1 --q0 0,0.5,0,-1,0,0.5,0 --rate 500 --seconds 5
//
// Fields: `--field analytic` (LogLinearField, gains --gain-pos / --gain-rot) or an exported SE(3) model
// (`--field model.safetensors`, VectorField through SE3FieldAdapter); make_field below is the one place.
// Targets: --target-q (FK of a configuration) or --target x,y,z,rx,ry,rz (position + rotation vector, base frame);
// without either, the field's own default target.
// CSV columns: t, q_i, x, y, z, rx, ry, rz (rotation vector of the tool), cmd_i, position_error, rotation_error,
// cycle_time_us (wall time of update()), fault.
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "liesvf/control/controller.hpp"
#include "liesvf/control/rate_loop.hpp"
#include "liesvf/control/robot.hpp"
#include "liesvf/control/sim.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/analytic_field.hpp"
#include "liesvf/field/task_adapters.hpp"
#include "liesvf/field/vector_field.hpp"

namespace {

const char* kUsage = R"(usage: liesvf_run --urdf FILE --base LINK --tip LINK [options]
  --field analytic|FILE.safetensors   task-space field (default analytic)
  --gain-pos K --gain-rot K           analytic field gains [1/s] (default 2, 2)
  --target-q q1,...,qn | --target x,y,z,rx,ry,rz
  --q0 q1,...,qn                      start (default: mid-point of the joint limits)
  --rate HZ (500)  --seconds S (5)  --fast (no real-time pacing)  --rt-priority P (try SCHED_FIFO)
  --csv FILE (liesvf_run.csv)
  --damping L (0.05)  --eps E (0.05)  --nullspace-gain K (0)  --velocity-scale S (1)  --margin M (0.01)
  --max-linear V  --max-angular W    task speed limits
  --limit-gain K (0)  --limit-zone Z (0.1)   null-space joint-limit repulsion, band = Z x each joint's range
  --lag TAU (0)  --noise STD (0)  --seed N (0)   simulator: actuator lag, measurement noise
)";

struct UsageError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

std::vector<double> parse_list(const std::string& s, const std::string& flag) {
  std::vector<double> out;
  std::stringstream ss(s);
  std::string item;
  while (std::getline(ss, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || end == item.c_str() || *end != '\0') throw UsageError(flag + ": not a number: '" + item + "'");
    out.push_back(v);
  }
  return out;
}

double parse_number(const std::string& s, const std::string& flag) {
  const auto v = parse_list(s, flag);
  if (v.size() != 1) throw UsageError(flag + " takes one number");
  return v[0];
}

Eigen::VectorXd to_vector(const std::vector<double>& v) {
  return Eigen::Map<const Eigen::VectorXd>(v.data(), static_cast<Eigen::Index>(v.size()));
}

struct FieldSpec {
  std::string source = "analytic";  // "analytic" or a model file
  double gain_pos = 2.0, gain_rot = 2.0;
  Eigen::Matrix4d target = Eigen::Matrix4d::Identity();  // the analytic field's default target
};

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

/// The one place that turns a --field argument into a TaskSpaceField.
std::unique_ptr<liesvf::TaskSpaceField> make_field(const FieldSpec& spec) {
  if (spec.source == "analytic")
    return std::make_unique<liesvf::LogLinearField>(spec.gain_pos, spec.gain_rot, spec.target);
  if (ends_with(spec.source, ".safetensors"))  // a learned SE(3) field (ModelError for other groups)
    return std::make_unique<liesvf::SE3FieldAdapter>(liesvf::VectorField::load(spec.source));
  throw UsageError("--field must be 'analytic' or a .safetensors model, got '" + spec.source + "'");
}

}  // namespace

int main(int argc, char** argv) {
  std::map<std::string, std::string> opt;
  bool fast = false;
  try {
    for (int i = 1; i < argc; ++i) {
      const std::string a = argv[i];
      if (a == "-h" || a == "--help") {
        std::cout << kUsage;
        return 0;
      }
      if (a == "--fast") {
        fast = true;
        continue;
      }
      if (a.rfind("--", 0) != 0 || i + 1 >= argc) throw UsageError("bad argument '" + a + "'");
      opt[a.substr(2)] = argv[++i];
    }
    static const char* known[] = {"urdf", "base", "tip", "field", "gain-pos", "gain-rot", "target-q", "target", "q0",
                                  "rate", "seconds", "rt-priority", "csv", "damping", "eps", "nullspace-gain",
                                  "velocity-scale", "margin", "max-linear", "max-angular", "limit-gain",
                                  "limit-zone", "lag", "noise", "seed"};
    for (const auto& kv : opt) {
      bool ok = false;
      for (const char* k : known) ok = ok || kv.first == k;
      if (!ok) throw UsageError("unknown option --" + kv.first);
    }
    for (const char* req : {"urdf", "base", "tip"})
      if (!opt.count(req)) throw UsageError(std::string("--") + req + " is required");
  } catch (const UsageError& e) {
    std::cerr << "liesvf_run: " << e.what() << "\n" << kUsage;
    return 2;
  }
  auto num = [&](const char* k, double def) { return opt.count(k) ? parse_number(opt[k], std::string("--") + k) : def; };

  try {
    const liesvf::Robot robot = liesvf::Robot::from_urdf_file(opt["urdf"], opt["base"], opt["tip"]);
    const int n = robot.dof();
    const auto& L = robot.limits();
    Eigen::VectorXd q0(n);
    for (int i = 0; i < n; ++i)
      q0(i) = std::isfinite(L.lower(i) + L.upper(i)) ? 0.5 * (L.lower(i) + L.upper(i)) : 0.0;
    if (opt.count("q0")) q0 = to_vector(parse_list(opt["q0"], "--q0"));
    if (q0.size() != n) throw UsageError("--q0 needs " + std::to_string(n) + " values");

    bool have_target = false;
    Eigen::Matrix4d target = Eigen::Matrix4d::Identity();
    if (opt.count("target-q")) {
      const Eigen::VectorXd qt = to_vector(parse_list(opt["target-q"], "--target-q"));
      if (qt.size() != n) throw UsageError("--target-q needs " + std::to_string(n) + " values");
      target = robot.fk(qt);
      have_target = true;
    } else if (opt.count("target")) {
      const auto v = parse_list(opt["target"], "--target");
      if (v.size() != 6) throw UsageError("--target needs x,y,z,rx,ry,rz");
      const Eigen::Vector3d w(v[3], v[4], v[5]);
      if (w.norm() > 0) target.topLeftCorner<3, 3>() = Eigen::AngleAxisd(w.norm(), w.normalized()).toRotationMatrix();
      target.topRightCorner<3, 1>() = Eigen::Vector3d(v[0], v[1], v[2]);
      have_target = true;
    }

    FieldSpec spec;
    if (opt.count("field")) spec.source = opt["field"];
    spec.gain_pos = num("gain-pos", 2.0);
    spec.gain_rot = num("gain-rot", 2.0);
    if (spec.source == "analytic" && !have_target) throw UsageError("the analytic field needs --target-q or --target");
    spec.target = target;
    std::shared_ptr<liesvf::TaskSpaceField> field = make_field(spec);

    const double rate = num("rate", 500.0), seconds = num("seconds", 5.0);
    liesvf::ControllerParams p;
    p.period = 1.0 / rate;
    p.damping = num("damping", p.damping);
    p.singular_threshold = num("eps", p.singular_threshold);
    p.nullspace_gain = num("nullspace-gain", 0.0);
    p.limit_avoidance_gain = num("limit-gain", 0.0);
    p.limit_avoidance_zone = num("limit-zone", p.limit_avoidance_zone);
    p.velocity_scale = num("velocity-scale", 1.0);
    p.position_margin = num("margin", 0.01);
    p.max_linear_speed = num("max-linear", p.max_linear_speed);
    p.max_angular_speed = num("max-angular", p.max_angular_speed);
    liesvf::VelocityController ctrl(robot, field, p);

    liesvf::SimParams sp;
    sp.actuator_time_constant = num("lag", 0.0);
    sp.position_noise_std = num("noise", 0.0);
    sp.seed = static_cast<std::uint64_t>(num("seed", 0.0));
    liesvf::Sim sim(robot, q0, sp);

    if (opt.count("rt-priority")) {
      std::string why;
      if (!liesvf::make_thread_realtime(static_cast<int>(num("rt-priority", 0)), &why))
        std::cerr << "liesvf_run: running without real-time scheduling (" << why << ")\n";
    }

    liesvf::RateLoop loop(rate);
    liesvf::SimulateOptions so;
    so.rate = rate;
    so.seconds = seconds;
    if (!fast) {
      // Paced: each step waits for its deadline; the controller's clock is the loop's grid (CLOCK_MONOTONIC).
      loop.start();
      so.t0 = loop.deadline();
      so.on_step = [&loop](int k, double) {
        if (k > 0) loop.wait();
      };
    }
    if (have_target) ctrl.set_target(target, so.t0);
    const liesvf::Trajectory tr = liesvf::simulate(ctrl, sim, so);

    const std::string csv = opt.count("csv") ? opt["csv"] : "liesvf_run.csv";
    std::ofstream out(csv);
    if (!out) throw liesvf::IoError("cannot write " + csv);
    out << "t";
    for (int i = 0; i < n; ++i) out << ",q" << i;
    out << ",x,y,z,rx,ry,rz";
    for (int i = 0; i < n; ++i) out << ",cmd" << i;
    out << ",position_error,rotation_error,cycle_time_us,fault\n";
    out.precision(10);
    for (int k = 0; k < tr.rows(); ++k) {
      out << tr.t(k) - so.t0;
      for (int i = 0; i < n; ++i) out << ',' << tr.q(k, i);
      for (int i = 0; i < 6; ++i) out << ',' << tr.pose(k, i);
      for (int i = 0; i < n; ++i) out << ',' << tr.command(k, i);
      out << ',' << tr.position_error(k) << ',' << tr.rotation_error(k) << ',' << tr.cycle_time(k) * 1e6 << ','
          << liesvf::to_string(tr.fault[static_cast<std::size_t>(k)]) << '\n';
    }
    out.close();

    std::vector<double> ct(tr.cycle_time.data(), tr.cycle_time.data() + tr.rows());
    std::sort(ct.begin(), ct.end());
    int faulted = 0;
    for (auto f : tr.fault) faulted += f != liesvf::Fault::None;
    const int last = tr.rows() - 1;
    std::printf("liesvf_run: %d steps at %g Hz (%s), %d-DoF %s -> %s\n", tr.rows(), rate,
                fast ? "unpaced" : "real-time paced", n, opt["base"].c_str(), opt["tip"].c_str());
    std::printf("  final position error %.3g m, rotation error %.3g rad\n", tr.position_error(last),
                tr.rotation_error(last));
    std::printf("  update(): median %.2f us, p99 %.2f us, max %.2f us\n", ct[ct.size() / 2] * 1e6,
                ct[std::min(ct.size() - 1, static_cast<std::size_t>(0.99 * ct.size()))] * 1e6, ct.back() * 1e6);
    if (!fast) {
      const auto st = loop.stats();
      std::printf("  loop: overruns %llu (missed %llu), period error mean %.1f us, p99 %.1f us, max %.1f us\n",
                  static_cast<unsigned long long>(st.overruns), static_cast<unsigned long long>(st.missed),
                  st.mean_period_error * 1e6, st.p99_period_error * 1e6, st.max_period_error * 1e6);
    }
    std::printf("  faulted steps %d (%s); log %s\n", faulted, liesvf::to_string(ctrl.fault()), csv.c_str());
    return 0;
  } catch (const UsageError& e) {
    std::cerr << "liesvf_run: " << e.what() << "\n" << kUsage;
    return 2;
  } catch (const std::exception& e) {
    std::cerr << "liesvf_run: " << e.what() << "\n";
    return 1;
  }
}
