#pragma once
// The obstacle primitives of a scene (world frame) and their exact signed distances and gradients.
//
// Every function here is closed form, noexcept and allocation-free (it runs in a 1 kHz control loop). The signed
// distance d(x) is negative inside the obstacle, 0 on its surface and positive outside; the gradient is
// d d / d x, a unit vector wherever d is differentiable. On the measure-zero sets where it is not, the gradient
// returned is still a unit vector, chosen deterministically (each primitive states its choice), so a caller that
// pushes along it always moves away from the obstacle's interior at unit rate (a one-sided derivative there).
//
// The primitives take their parameters as given; a Scene checks and canonicalises them (positive radii and half
// extents, distinct segment ends, a non-zero normal, a rotation within 1e-6: scene.hpp). Query points are not
// checked: a NaN gives a NaN distance (Scene::distance checks for it), coordinates must stay well below 1e150 m
// (squares must not overflow).
#include <Eigen/Core>
#include <variant>

namespace liesvf {

/// The ball |x - center| <= radius.
struct Sphere {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

/// The box {center + rotation q : |q_i| <= half_extents_i}: the box frame's axes are rotation's columns.
struct Box {
  Eigen::Vector3d center = Eigen::Vector3d::Zero();
  Eigen::Vector3d half_extents = Eigen::Vector3d::Zero();
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
};

/// The points within radius of the segment a-b (a cylinder with hemispherical ends).
struct Capsule {
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

/// The solid cylinder of axis a-b and radius `radius`, capped by flat discs at a and b.
struct Cylinder {
  Eigen::Vector3d a = Eigen::Vector3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  double radius = 0.0;
};

/// The half-space {x : (x - point) . normal <= 0}: the obstacle is the side the normal points away from (a floor
/// with normal +z is everything below `point`). The normal need not be unit (a Scene stores it unit).
struct Plane {
  Eigen::Vector3d point = Eigen::Vector3d::Zero();
  Eigen::Vector3d normal = Eigen::Vector3d::UnitZ();
};

/// One obstacle of a scene. The index order is the type order of obstacle_type_name.
using Obstacle = std::variant<Sphere, Box, Capsule, Cylinder, Plane>;

/// "sphere", "box", "capsule", "cylinder" or "plane": the YAML `type` of the obstacle.
const char* obstacle_type_name(const Obstacle& obstacle) noexcept;

/// |x - c| - r. Gradient (x - c) / |x - c|; at the centre, +z.
double signed_distance(const Sphere& s, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept;
/// Outside: |q - clamp(q)| for the box coordinates q = R^T (x - c) (the distance to the projection onto the box);
/// inside: max_i (|q_i| - h_i) (minus the depth below the nearest face). Gradient: outside R (q - clamp(q)) / d;
/// inside and on the surface, the outward normal of the nearest face, +-R e_k. On the medial planes inside (two or
/// more faces equally near) and on edges and corners, the face of the lowest axis k; on the plane q_k = 0 (which
/// only a cube-like tie reaches), +R e_k.
double signed_distance(const Box& b, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept;
/// |x - p| - r, p the nearest point of the segment. Gradient (x - p) / |x - p|; on the segment itself, a unit
/// vector perpendicular to it (the cross product of b - a with the coordinate axis least aligned with it).
double signed_distance(const Capsule& c, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept;
/// With rho the distance from the axis and s the signed axial offset from the midpoint (half length h):
/// w = (rho - r, |s| - h); outside |max(w, 0)|, inside max(w_1, w_2). Gradient: outside the normalised
/// combination of the radial direction and +-axis; inside, the radial direction if w_1 >= w_2 (the side wall is
/// nearer, ties included), else +-axis (towards b for s >= 0). On the axis the radial direction is the capsule's
/// perpendicular (above).
double signed_distance(const Cylinder& c, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept;
/// (x - point) . n / |n|. Gradient n / |n| (everywhere differentiable).
double signed_distance(const Plane& p, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept;
/// The primitive's signed distance, whichever it is.
double signed_distance(const Obstacle& o, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept;

}  // namespace liesvf
