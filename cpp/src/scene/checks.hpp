#pragma once
// Checking and canonicalising obstacles as they enter a scene (the rules: scene.hpp), shared by the constructor,
// replace and the YAML and URDF loaders, so every way in refuses the same things with the same words.
#include <Eigen/Core>
#include <string>

#include "liesvf/scene/primitives.hpp"

namespace liesvf {
namespace detail {

constexpr double kMaxExtent = 1e6;    // m: every coordinate and length; squares then stay far from overflow
constexpr double kMinSegment = 1e-9;  // m: capsule and cylinder ends at least this far apart (the axis divides by it)

enum class Problem { kNone, kDomain, kModel };

/// What is wrong with `o`, if anything: kDomain (not finite, beyond 1e6 m, not a rotation) or kModel (a radius or
/// half extent <= 0, a == b, a zero normal); its description ("radius must be > 0, got -0.1") goes to `what`, which
/// is written (allocating) only then.
Problem find_problem(const Obstacle& o, std::string& what);
/// `o` stored canonical: a plane's normal unit, a box's rotation the nearest rotation. For an `o` without problem.
Obstacle canonical(const Obstacle& o) noexcept;
/// Throws DomainError or ModelError with `message`.
[[noreturn]] void throw_problem(Problem p, const std::string& message);

/// `o` canonical, or a DomainError / ModelError "<where()> (<type>): <problem>". where() (e.g. "obstacles[2]") is
/// called only on failure, so a check that passes allocates nothing.
template <class Where>
Obstacle checked_obstacle(const Obstacle& o, const Where& where) {
  std::string what;
  const Problem p = find_problem(o, what);
  if (p != Problem::kNone) throw_problem(p, where() + " (" + obstacle_type_name(o) + "): " + what);
  return canonical(o);
}

/// margin if finite and in [0, 1e6] m, else DomainError (not finite, too large) / ModelError (negative)
/// "<where>margin ...".
double checked_margin(double margin, const std::string& where);

/// The rotation of URDF's rpy: Rz(yaw) Ry(pitch) Rx(roll).
Eigen::Matrix3d rpy_rotation(const Eigen::Vector3d& rpy) noexcept;

/// "0.25" / "[0.1, 0, -2]": numbers in messages.
std::string fmt(double v);
std::string fmt(const Eigen::Vector3d& v);

}  // namespace detail
}  // namespace liesvf
