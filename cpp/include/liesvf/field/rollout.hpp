#pragma once
// The options and the result of VectorField::rollout (liesvf/field/vector_field.hpp): a batch of starts integrated
// on the group by explicit steps of the group's exact motion, as a controller at a fixed rate moves the pose:
//   SO2, SO3:  R' = Exp(omega h) R (world-frame omega);   SE2, SE3: also p' = p + p_dot h;
//   S2:        x' = exp_x(P v h) (P the tangent projection at x; renormalised).
// Each start is integrated on its own (one thread owns a block of starts), so a start can stop when it arrives.
#include <cstddef>
#include <cstdint>
#include <vector>

namespace liesvf {

struct RolloutOptions {
  double dt = 0.01;       ///< the step (s), > 0
  long steps = 0;         ///< steps of dt per start (at most: a start may stop when it arrives), >= 0
  /// Arrival: within `tolerance` of the target, metres (position) and radians (rotation, or the geodesic angle on
  /// S2), both. 0: arrival is not checked (every start runs every step).
  double tolerance = 0.0;
  bool stop_on_arrival = true;  ///< a start that arrives is not integrated further (it stays where it arrived)
  /// > 0: each step of dt is split into sub-steps of at most max_step (|v| h <= max_step, |v| the Euclidean norm
  /// of the public velocity; for ModulatedField::rollout, of the field's before the modulation slows it), at most
  /// max_substeps of them (what is left of dt after that is skipped). 0: one step of dt.
  double max_step = 0.0;
  int max_substeps = 1000;
  long keep_every = 0;  ///< > 0: keep the start and every keep_every-th state (a stopped start repeats its last)
  int threads = 0;      ///< 0: one per hardware thread (fewer for small batches)
};

struct RolloutResult {
  std::size_t batch = 0;
  std::vector<double> final_poses;        ///< batch x rows x cols, each pose row-major
  std::vector<double> arrival_time;       ///< first time within tolerance (0: at the start); +inf: never
  std::vector<double> max_speed;          ///< the largest |v| met on each start's path
  std::vector<std::uint8_t> non_finite;   ///< 1: the velocity became non-finite; the start is frozen there
  std::vector<long> steps_taken;          ///< steps of dt integrated (less than steps when it stopped)
  /// ModulatedField::rollout: the least clearance met on each start's path, the start included (empty otherwise)
  std::vector<double> min_clearance;
  std::size_t kept = 0;                   ///< states kept per start (0 without keep_every)
  std::vector<double> path;               ///< kept x batch x rows x cols
};

}  // namespace liesvf
