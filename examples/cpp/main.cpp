// A short real-time control loop against an installed liesvf: a KUKA LWR 4 arm (kinematic simulation) driven to
// a target pose by the analytic field through VelocityController, paced at 500 Hz by RateLoop.
//   app <path/to/kuka_lwr4.urdf> [seconds]
// Exits 0 when the tool reached the target (1 mm, 1e-3 rad) without a fault.
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include <liesvf/field/analytic_field.hpp>
#include <liesvf/control/controller.hpp>
#include <liesvf/control/rate_loop.hpp>
#include <liesvf/control/robot.hpp>
#include <liesvf/control/sim.hpp>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s kuka_lwr4.urdf [seconds]\n", argv[0]);
    return 2;
  }
  const double seconds = argc > 2 ? std::atof(argv[2]) : 2.0;
  try {
    // Off-line: model, field, controller, simulator (all allocation happens here).
    const liesvf::Robot robot = liesvf::Robot::from_urdf_file(argv[1], "world", "R_endeffector_link");
    Eigen::VectorXd q_goal(7), q0(7);
    q_goal << 0.3, 0.6, -0.2, -1.2, 0.4, 0.7, 0.1;
    q0 << 0.1, 0.4, 0.0, -1.0, 0.2, 0.5, 0.0;
    const Eigen::Matrix4d target = robot.fk(q_goal);
    auto field = std::make_shared<liesvf::LogLinearField>(4.0, 4.0, target);
    const double rate = 500.0;
    liesvf::ControllerParams params;
    params.period = 1.0 / rate;
    params.position_margin = 0.01;
    params.target_timeout = 2.0;  // a target older than this stops the arm; the loop refreshes it below
    liesvf::VelocityController controller(robot, field, params);
    liesvf::Sim sim(robot, q0);
    liesvf::RateLoop loop(rate);
    loop.start();
    controller.set_target(target, loop.deadline());

    // On-line: each cycle waits for its absolute deadline, then measure -> update -> command.
    const long steps = static_cast<long>(seconds * rate);
    for (long k = 0; k < steps; ++k) {
      loop.wait();
      if (k % static_cast<long>(0.5 * rate) == 0) controller.set_target(target, loop.deadline());  // keep-alive
      if (!controller.update(sim.measured(), loop.deadline())) break;
      sim.step(controller.command(), 1.0 / rate);
    }

    Eigen::Matrix4d pose = robot.fk(sim.q());
    const double pos_err = (pose.topRightCorner<3, 1>() - target.topRightCorner<3, 1>()).norm();
    const Eigen::Matrix3d dR = target.topLeftCorner<3, 3>().transpose() * pose.topLeftCorner<3, 3>();
    const double rot_err = liesvf::detail::rotation_angle(dR);
    const liesvf::PeriodStats st = loop.stats();
    std::printf("example: %ld cycles, position error %.3g m, rotation error %.3g rad, fault %s, overruns %llu, "
                "p99 period error %.1f us\n",
                steps, pos_err, rot_err, liesvf::to_string(controller.fault()),
                static_cast<unsigned long long>(st.overruns), st.p99_period_error * 1e6);
    const bool ok = controller.fault() == liesvf::Fault::None && pos_err <= 1e-3 && rot_err <= 1e-3;
    return ok ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "example: %s\n", e.what());
    return 1;
  }
}
