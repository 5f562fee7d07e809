// The concurrent paths, in one small file that scripts/test_hardening.sh also builds under ThreadSanitizer:
// the controller's set_target/update hand-over, the RealtimeBuffer, and the multi-threaded batch evaluation of an
// Euler and of a spline field (one shared model, a Workspace per thread).
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "field_test_helpers.hpp"
#include "liesvf/control/controller.hpp"
#include "liesvf/control/realtime_buffer.hpp"
#include "liesvf/control/robot.hpp"
#include "liesvf/control/sim.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/field/analytic_field.hpp"
#include "liesvf/field/vector_field.hpp"
#include "spline_test_helpers.hpp"

using liesvf::ControllerParams;
using liesvf::DomainError;
using liesvf::Group;
using liesvf::kGroups;
using liesvf::LogLinearField;
using liesvf::Robot;
using liesvf::VectorField;
using liesvf::VelocityController;
using Vec = Eigen::VectorXd;
using Mat4 = Eigen::Matrix4d;
using Vector = VectorField::Vector;
using namespace liesvf_test;  // field_test_helpers.hpp, spline_test_helpers.hpp

namespace {

const std::string kUrdf = std::string(LIESVF_SOURCE_DIR) + "/urdf/";
Robot kuka() { return Robot::from_urdf_file(kUrdf + "kuka_lwr4.urdf", "world", "R_endeffector_link"); }
Vec kuka_goal() { return (Vec(7) << 0.3, 0.6, -0.2, -1.2, 0.4, 0.7, 0.1).finished(); }
double pos_err(const Mat4& A, const Mat4& B) { return (A.topRightCorner<3, 1>() - B.topRightCorner<3, 1>()).norm(); }
double rot_err(const Mat4& A, const Mat4& B) {
  return Eigen::AngleAxisd(B.topLeftCorner<3, 3>().transpose() * A.topLeftCorner<3, 3>()).angle();
}

// Records what target the field was handed; a consistent target has p = (c, c, c) and R = Rz(c).
class CheckingField : public liesvf::TaskSpaceField {
 public:
  long seen = 0, torn = 0;
  double last_c = -1;
  long backwards = 0;
  static Mat4 make(double c) {
    Mat4 H = Mat4::Identity();
    H.topLeftCorner<3, 3>() = Eigen::AngleAxisd(c, Eigen::Vector3d::UnitZ()).toRotationMatrix();
    H.topRightCorner<3, 1>().setConstant(c);
    return H;
  }
  bool twist(const Mat4&, const Mat4& target, liesvf::Vector6d& out) noexcept override {
    const double c = target(0, 3);
    ++seen;
    if (!(target(1, 3) == c && target(2, 3) == c && target(0, 0) == std::cos(c) && target(1, 0) == std::sin(c)))
      ++torn;
    if (c < last_c) ++backwards;  // the writer's values increase: the reader must never go back in time
    last_c = c;
    out.setZero();
    return true;
  }
  Mat4 default_target() const override { return make(0.0); }
};

}  // namespace

TEST(ClosedLoop, TargetMovedFromAnotherThreadMidRun) {
  const Robot r = kuka();
  const Mat4 H1 = r.fk(kuka_goal());
  Vec g2 = kuka_goal();
  g2(0) -= 0.4;
  g2(3) += 0.3;
  g2(5) -= 0.3;
  const Mat4 H2 = r.fk(g2);
  auto field = std::make_shared<LogLinearField>(2.5, 2.5, H1);
  ControllerParams p;
  p.period = 1.0 / 200.0;
  VelocityController ctrl(r, field, p);
  Vec q0 = kuka_goal();
  q0(1) += 0.3;
  liesvf::Sim sim(r, q0);
  std::atomic<int> row{0};
  std::atomic<bool> written{false};
  std::thread other([&] {
    while (row.load() < 800) std::this_thread::yield();
    ctrl.set_target(H2, 0.0);
    written = true;
  });
  liesvf::SimulateOptions opt;
  opt.rate = 200.0;
  opt.seconds = 10.0;
  opt.on_step = [&](int k, double) {
    row = k;
    if (k == 800)  // hand-shake so the change lands mid-run even on a loaded machine
      while (!written.load()) std::this_thread::yield();
  };
  const auto tr = liesvf::simulate(ctrl, sim, opt);
  other.join();
  // Converged to H1 before the change, then to H2.
  EXPECT_LT(tr.position_error(799), 1e-3);
  EXPECT_TRUE(tr.target[799].isApprox(H1));
  EXPECT_TRUE(tr.target[800].isApprox(H2));
  EXPECT_GT(tr.position_error(800), 0.05);
  Mat4 final_pose = r.fk(tr.q.row(tr.rows() - 1).transpose());
  EXPECT_LT(pos_err(final_pose, H2), 1e-3);
  EXPECT_LT(rot_err(final_pose, H2), 1e-3);
}

TEST(Concurrency, SetTargetWhileUpdatingNeverTears) {
  const Robot r = kuka();
  CheckingField field;
  VelocityController c;
  c.configure(r, &field, ControllerParams{});  // non-owning
  // Both sides run for the whole test: the writer until the reader is done, the reader for a fixed count.
  std::atomic<bool> reader_done{false};
  std::atomic<int> writes{0};
  std::thread writer([&] {
    int k = 0;
    while (!reader_done.load() || k < 1000) {
      ++k;
      c.set_target(CheckingField::make(1e-6 * k), 0.0);
    }
    writes = k;
  });
  Vec q = kuka_goal();
  long updates = 0, failed = 0, torn_used = 0;
  for (; updates < 30000; ++updates) {
    failed += !c.update(q, 0.0);
    const Mat4& used = c.target();
    torn_used += used(1, 3) != used(0, 3);
  }
  reader_done = true;
  EXPECT_EQ(failed, 0);
  EXPECT_EQ(torn_used, 0);
  writer.join();
  c.update(q, 0.0);
  EXPECT_EQ(field.torn, 0);
  EXPECT_EQ(field.backwards, 0);
  EXPECT_EQ(c.target()(0, 3), 1e-6 * writes.load());  // the last write is what the reader ends on
  std::printf("[concurrency] %ld updates against %d set_target calls\n", updates, writes.load());
}

TEST(Concurrency, RealtimeBufferLargePayload) {
  struct Payload {
    std::array<double, 64> v{};
  };
  liesvf::RealtimeBuffer<Payload> buf;
  std::atomic<bool> done{false};
  auto writer = [&](int id) {
    Payload p;
    for (int k = 1; k <= 20000; ++k) {
      p.v.fill(id * 1e6 + k);
      buf.write(p);
    }
  };
  std::thread w1(writer, 1), w2(writer, 2);  // two writers: serialised among themselves
  std::thread closer([&] {
    w1.join();
    w2.join();
    done = true;
  });
  long reads = 0, torn = 0;
  while (!done.load() || reads < 1000) {
    const Payload& p = buf.read();
    for (double x : p.v) torn += x != p.v[0];
    ++reads;
  }
  closer.join();
  EXPECT_EQ(torn, 0);
  const double last = buf.read().v[0];
  EXPECT_TRUE(last == 1e6 + 20000 || last == 2e6 + 20000);
}

TEST(VectorField, BatchEvaluateMatchesSingleEvaluations) {
  std::mt19937 gen(19);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    const VectorField f = field_for(g, 23);
    VectorField::Workspace ws(f);
    const std::size_t B = 300;
    const int per = f.pose_rows() * f.pose_cols(), m = f.velocity_dim();
    std::vector<double> poses(B * per);
    std::vector<Eigen::MatrixXd> xs;
    for (std::size_t i = 0; i < B; ++i) {
      xs.push_back(random_pose(g, f.target(), bounds_of(f), gen, 1.2));
      const std::vector<double> rm = row_major(xs.back());
      std::copy(rm.begin(), rm.end(), poses.begin() + i * per);
    }
    for (int threads : {1, 3}) {
      std::vector<double> out(B * m, NAN);
      f.evaluate(poses.data(), B, out.data(), threads);
      const Eigen::MatrixXd T2 = random_target(g, gen);
      std::vector<double> out2(B * m, NAN);
      f.evaluate(poses.data(), B, out2.data(), T2, threads);
      for (std::size_t i = 0; i < B; i += 7) {
        const Vector v = f.velocity(ws, xs[i]), v2 = f.velocity(ws, xs[i], T2);
        for (int j = 0; j < m; ++j) {
          EXPECT_EQ(out[i * m + j], v(j));
          EXPECT_EQ(out2[i * m + j], v2(j));
        }
      }
    }
    // A bad pose is reported by index.
    std::vector<double> bad = poses;
    bad[200 * per] = NAN;
    std::vector<double> out(B * m);
    try {
      f.evaluate(bad.data(), B, out.data(), 3);
      ADD_FAILURE() << "no exception";
    } catch (const DomainError& e) {
      EXPECT_NE(std::string(e.what()).find("pose 200"), std::string::npos) << e.what();
    }
    EXPECT_THROW(f.evaluate(poses.data(), B, out.data(), Eigen::MatrixXd::Zero(f.pose_rows(), f.pose_cols())),
                 DomainError);
  }
}

TEST(SplineFlow, BatchEvaluateOnThreadsMatchesSingleEvaluations) {
  std::mt19937 gen(41);
  for (Group g : kGroups) {
    SCOPED_TRACE(liesvf::group_name(g));
    const VectorField f = spline_field(g, 25);
    VectorField::Workspace ws(f);
    const std::size_t B = 200;
    const int m = f.velocity_dim();
    std::vector<double> poses;
    std::vector<Eigen::MatrixXd> xs;
    for (std::size_t i = 0; i < B; ++i) {
      xs.push_back(random_pose(f.group(), f.target(), bounds_of(f), gen, 1.2));  // some outside the domain
      const std::vector<double> rm = row_major(xs.back());
      poses.insert(poses.end(), rm.begin(), rm.end());
    }
    std::vector<double> out(B * m, NAN);
    f.evaluate(poses.data(), B, out.data(), 3);
    for (std::size_t i = 0; i < B; ++i) {
      const Vector v = f.velocity(ws, xs[i]);
      for (int j = 0; j < m; ++j) EXPECT_EQ(out[i * m + j], v(j));
    }
  }
}
