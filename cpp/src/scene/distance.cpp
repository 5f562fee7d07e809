// The real-time part of the scene: each primitive's exact signed distance and gradient, and the scene's minimum
// (primitives.hpp, scene.hpp). noexcept and allocation-free; one translation unit so the scene loop inlines them.
#include <Eigen/Geometry>  // cross
#include <algorithm>
#include <cmath>
#include <limits>

#include "liesvf/scene/primitives.hpp"
#include "liesvf/scene/scene.hpp"

namespace liesvf {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// The unit vector perpendicular to w (non-zero) used where the radial direction of a capsule or cylinder is
// undefined (on the axis): w x e_k with e_k the coordinate axis least aligned with w, so the choice is
// deterministic and well conditioned.
inline Eigen::Vector3d perpendicular(const Eigen::Vector3d& w) noexcept {
  const Eigen::Vector3d m = w.cwiseAbs();
  const int k = m.x() <= m.y() ? (m.x() <= m.z() ? 0 : 2) : (m.y() <= m.z() ? 1 : 2);
  return w.cross(Eigen::Vector3d::Unit(k)).normalized();
}

// sign with sign(0) = +1: the measure-zero choice of the box and cylinder (towards b, towards +R e_k)
inline double sign_of(double v) noexcept { return v >= 0.0 ? 1.0 : -1.0; }

inline double sphere(const Sphere& s, const Eigen::Vector3d& x, Eigen::Vector3d& g) noexcept {
  const Eigen::Vector3d v = x - s.center;
  const double n = v.norm();
  if (n > 0.0) {
    g = v / n;
  } else {
    g = Eigen::Vector3d::UnitZ();  // the centre: every direction is a one-sided derivative; +z
  }
  return n - s.radius;
}

inline double box(const Box& b, const Eigen::Vector3d& x, Eigen::Vector3d& g) noexcept {
  const Eigen::Vector3d q = b.rotation.transpose() * (x - b.center);
  const Eigen::Vector3d& h = b.half_extents;
  // outside: the distance to the projection onto the box, clamp(q)
  const Eigen::Vector3d out = q - q.cwiseMax(-h).cwiseMin(h);
  const double n = out.norm();
  if (n > 0.0) {
    g = b.rotation * (out / n);
    return n;
  }
  // inside or on the surface: the nearest face; ties go to the lowest axis (strict >)
  int k = 0;
  double depth = std::abs(q.x()) - h.x();
  for (int i = 1; i < 3; ++i) {
    const double w = std::abs(q[i]) - h[i];
    if (w > depth) {
      depth = w;
      k = i;
    }
  }
  g = sign_of(q[k]) * b.rotation.col(k);
  return depth;
}

inline double capsule(const Capsule& c, const Eigen::Vector3d& x, Eigen::Vector3d& g) noexcept {
  const Eigen::Vector3d ab = c.b - c.a;
  const double t = std::clamp((x - c.a).dot(ab) / ab.squaredNorm(), 0.0, 1.0);
  const Eigen::Vector3d v = x - (c.a + t * ab);
  const double n = v.norm();
  if (n > 0.0) {
    g = v / n;
  } else {
    g = perpendicular(ab);  // on the segment
  }
  return n - c.radius;
}

inline double cylinder(const Cylinder& c, const Eigen::Vector3d& x, Eigen::Vector3d& g) noexcept {
  const Eigen::Vector3d ab = c.b - c.a;
  const double length = ab.norm();
  const Eigen::Vector3d u = ab / length;
  const Eigen::Vector3d d = x - 0.5 * (c.a + c.b);
  const double s = d.dot(u);                 // axial offset from the midpoint
  const Eigen::Vector3d radial = d - s * u;  // the component off the axis
  const double rho = radial.norm();
  const double w1 = rho - c.radius, w2 = std::abs(s) - 0.5 * length;
  const Eigen::Vector3d e_r = rho > 0.0 ? Eigen::Vector3d(radial / rho) : perpendicular(ab);
  const Eigen::Vector3d e_s = sign_of(s) * u;
  if (w1 > 0.0 || w2 > 0.0) {  // outside: the 2-D (rho, |s|) distance to the rectangle [0, r] x [0, h]
    const double o1 = std::max(w1, 0.0), o2 = std::max(w2, 0.0);
    const double n = std::sqrt(o1 * o1 + o2 * o2);
    g = (o1 / n) * e_r + (o2 / n) * e_s;
    return n;
  }
  if (w1 >= w2) {  // the side wall is nearer (or as near)
    g = e_r;
    return w1;
  }
  g = e_s;
  return w2;
}

inline double plane(const Plane& p, const Eigen::Vector3d& x, Eigen::Vector3d& g) noexcept {
  const double n = p.normal.norm();
  g = p.normal / n;
  return (x - p.point).dot(g);
}

// The dispatch on the variant's index (std::visit may throw bad_variant_access; these alternatives never leave the
// variant valueless, and get_if does not throw).
inline double dispatch(const Obstacle& o, const Eigen::Vector3d& x, Eigen::Vector3d& g) noexcept {
  switch (o.index()) {
    case 0: return sphere(*std::get_if<Sphere>(&o), x, g);
    case 1: return box(*std::get_if<Box>(&o), x, g);
    case 2: return capsule(*std::get_if<Capsule>(&o), x, g);
    case 3: return cylinder(*std::get_if<Cylinder>(&o), x, g);
    case 4: return plane(*std::get_if<Plane>(&o), x, g);
    default: g.setConstant(kNaN); return kNaN;
  }
}

}  // namespace

const char* obstacle_type_name(const Obstacle& obstacle) noexcept {
  static constexpr const char* kNames[] = {"sphere", "box", "capsule", "cylinder", "plane"};
  static_assert(std::variant_size_v<Obstacle> == 5, "one name per obstacle type");
  const std::size_t i = obstacle.index();
  return i < 5 ? kNames[i] : "invalid";
}

double signed_distance(const Sphere& s, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept {
  return sphere(s, x, gradient);
}
double signed_distance(const Box& b, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept {
  return box(b, x, gradient);
}
double signed_distance(const Capsule& c, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept {
  return capsule(c, x, gradient);
}
double signed_distance(const Cylinder& c, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept {
  return cylinder(c, x, gradient);
}
double signed_distance(const Plane& p, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept {
  return plane(p, x, gradient);
}
double signed_distance(const Obstacle& o, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) noexcept {
  return dispatch(o, x, gradient);
}

double Scene::distance(const Eigen::Vector3d& x, Eigen::Vector3d& gradient, std::size_t* nearest) const noexcept {
  if (nearest) *nearest = npos;
  if (!x.allFinite()) {
    gradient.setConstant(kNaN);
    return kNaN;
  }
  double best = kInf;
  gradient.setZero();
  Eigen::Vector3d g;
  const std::size_t n = obstacles_.size();
  for (std::size_t i = 0; i < n; ++i) {
    const double d = dispatch(obstacles_[i], x, g);
    if (d < best) {  // strict: ties keep the lowest index
      best = d;
      gradient = g;
      if (nearest) *nearest = i;
    }
  }
  return best;
}

double Scene::distance(const Eigen::Vector3d& x) const noexcept {
  Eigen::Vector3d g;
  return distance(x, g, nullptr);
}

double Scene::obstacle_distance(std::size_t i, const Eigen::Vector3d& x, Eigen::Vector3d& gradient) const noexcept {
  if (i >= obstacles_.size() || !x.allFinite()) {
    gradient.setConstant(kNaN);
    return kNaN;
  }
  return dispatch(obstacles_[i], x, gradient);
}

}  // namespace liesvf
