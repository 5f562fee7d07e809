#pragma once
// A scene: obstacles in the world frame with a margin, and the exact signed distance to the nearest one.
//
// The scene layer sits between lie and field (docs/architecture.md): it uses only the lie layer (rotation checks);
// fields and the controller may use scenes.
//
// - Distances are geometric: to the obstacles' surfaces, negative inside (primitives.hpp states each formula and
//   the gradient's choice on the measure-zero sets). The margin is not subtracted: it is the clearance, in metres,
//   that the scene's users keep free around every obstacle (their safe set is distance >= margin).
// - The queries (distance, obstacle_distance) are noexcept, allocation-free and safe to call concurrently on a
//   const Scene. Everything else (construction, loading, replace) may allocate and throws liesvf errors.
// - Obstacles are checked when they enter the scene: every number finite (DomainError), every coordinate and length
//   within 1e6 m (DomainError), radii and half extents > 0, segment ends at least 1e-9 m apart, a non-zero plane
//   normal (ModelError); a box rotation must be a rotation within 1e-6 (lie::rotation_error; DomainError). They are
//   stored canonical: a plane's normal unit, a box's rotation the nearest rotation (so |gradient| = 1 to rounding).
#include <Eigen/Core>
#include <cstddef>
#include <string>
#include <vector>

#include "liesvf/scene/primitives.hpp"

namespace liesvf {

class Scene {
 public:
  /// No obstacle (distance +inf everywhere), margin 0.
  Scene() = default;
  /// Throws DomainError / ModelError naming the obstacle ("scene: obstacle 2 (capsule): radius must be > 0, ...")
  /// for an obstacle that fails the checks above, or for a margin that is not finite (DomainError) or negative
  /// (ModelError).
  explicit Scene(std::vector<Obstacle> obstacles, double margin = 0.0);

  /// A scene from a YAML file:
  ///   obstacles:
  ///     - {type: sphere, center: [x, y, z], radius: r}
  ///     - {type: box, center: [...], half_extents: [...], rpy: [roll, pitch, yaw]}   # rpy optional, default 0
  ///     - {type: capsule, a: [...], b: [...], radius: r}
  ///     - {type: cylinder, a: [...], b: [...], radius: r}
  ///     - {type: plane, point: [...], normal: [...]}
  ///   margin: m                                                                      # optional, default 0
  /// rpy as in URDF: R = Rz(yaw) Ry(pitch) Rx(roll). Errors name the entry ("obstacles[2] (capsule): radius must be
  /// > 0, got -0.03 (line 4)"): IoError (cannot read the file), FormatError (malformed YAML, more than one document,
  /// not a mapping, an unknown type, a missing / unknown / repeated key, a vector without 3 entries, a value that is
  /// not a number), DomainError (NaN / inf or a coordinate beyond 1e6 m), ModelError (radius or half extent <= 0,
  /// a == b, zero normal, negative margin). Nothing partial is returned.
  static Scene from_yaml_file(const std::string& path);
  /// As from_yaml_file, from the YAML text.
  static Scene from_yaml_string(const std::string& text);

  /// The collision geometry of a URDF: every link's <collision> boxes, spheres and cylinders (URDF cylinders lie
  /// along their local z axis, centred at the collision origin), placed in the root link's frame by composing the
  /// joint origins from the root, every movable joint at zero (revolute, continuous, prismatic: the origin alone;
  /// floating, planar: the identity motion). The obstacles come depth first from the root, a link's collisions in
  /// their order, its children in urdfdom's (by joint name). The URDF text gets the robot loader's checks (nesting
  /// depth, a cycle with no root). Throws IoError (cannot read), FormatError (not parsable URDF), ModelError (a mesh
  /// collision, naming the link; a link unreachable from the root or reached twice; a bad size, naming link and
  /// collision), DomainError / ModelError for the margin as in the constructor.
  static Scene from_urdf_file(const std::string& path, double margin = 0.0);
  /// As from_urdf_file, from the XML text.
  static Scene from_urdf_string(const std::string& xml, double margin = 0.0);

  std::size_t size() const noexcept { return obstacles_.size(); }
  bool empty() const noexcept { return obstacles_.empty(); }
  /// Metres kept free around every obstacle (>= 0); not subtracted from the distances.
  double margin() const noexcept { return margin_; }
  /// The obstacles, canonical (see above), in the order given.
  const std::vector<Obstacle>& obstacles() const noexcept { return obstacles_; }
  /// Obstacle i; ShapeError if i >= size().
  const Obstacle& obstacle(std::size_t i) const;

  /// Replaces obstacle i's geometry by `obstacle`, which must be of the same type (a moving obstacle; the scene's
  /// layout never changes, so no allocation on success). Checked as in the constructor; ShapeError if i >= size(),
  /// ModelError for another type. On a throw the scene is unchanged. Not thread-safe: no query may run on this
  /// scene meanwhile (a controller gets its scenes through a RealtimeBuffer, one writer and one reader of copies).
  void replace(std::size_t i, const Obstacle& obstacle);

  /// Sentinel of `nearest`: no obstacle (an empty scene or a non-finite x).
  static constexpr std::size_t npos = static_cast<std::size_t>(-1);

  /// The signed distance from x to the nearest obstacle (the minimum over obstacles) and its gradient, the nearest
  /// obstacle's (ties: the lowest index). An empty scene gives +inf and a zero gradient; a non-finite x gives NaN
  /// and a NaN gradient. `nearest`, if given, receives the obstacle's index (npos in both cases).
  double distance(const Eigen::Vector3d& x, Eigen::Vector3d& gradient, std::size_t* nearest = nullptr) const noexcept;
  /// The distance alone.
  double distance(const Eigen::Vector3d& x) const noexcept;
  /// Obstacle i's signed distance and gradient (primitives.hpp); NaN and a NaN gradient if i >= size() or x is not
  /// finite.
  double obstacle_distance(std::size_t i, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) const noexcept;

 private:
  std::vector<Obstacle> obstacles_;
  double margin_ = 0.0;
};

}  // namespace liesvf
