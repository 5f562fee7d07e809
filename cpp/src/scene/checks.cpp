// Checking and canonicalising obstacles as they enter a scene (checks.hpp; the rules: scene.hpp).
#include "checks.hpp"

#include <Eigen/Geometry>
#include <Eigen/SVD>
#include <cmath>
#include <sstream>

#include "liesvf/errors.hpp"
#include "liesvf/lie/common.hpp"

namespace liesvf {
namespace detail {
namespace {

// A problem and its description; the description is built only when there is one.
struct Checker {
  std::string& what;
  Problem found = Problem::kNone;

  bool fail(Problem p, const std::string& text) {
    if (found == Problem::kNone) {
      found = p;
      what = text;
    }
    return false;
  }
  bool number(const char* name, double v) {
    if (!std::isfinite(v)) return fail(Problem::kDomain, std::string(name) + " is not finite (" + fmt(v) + ")");
    if (std::abs(v) > kMaxExtent) {
      return fail(Problem::kDomain, std::string(name) + " is beyond 1e6 m (" + fmt(v) + ")");
    }
    return true;
  }
  bool point(const char* name, const Eigen::Vector3d& v) {
    if (!v.allFinite()) return fail(Problem::kDomain, std::string(name) + " is not finite (" + fmt(v) + ")");
    if (v.cwiseAbs().maxCoeff() > kMaxExtent) {
      return fail(Problem::kDomain, std::string(name) + " has a coordinate beyond 1e6 m (" + fmt(v) + ")");
    }
    return true;
  }
  bool positive(const char* name, double v) {
    if (!number(name, v)) return false;
    if (!(v > 0.0)) return fail(Problem::kModel, std::string(name) + " must be > 0, got " + fmt(v));
    return true;
  }
  bool positive(const char* name, const Eigen::Vector3d& v) {
    if (!point(name, v)) return false;
    if (!(v.minCoeff() > 0.0)) return fail(Problem::kModel, std::string(name) + " must be > 0, got " + fmt(v));
    return true;
  }
  void segment(const Eigen::Vector3d& a, const Eigen::Vector3d& b, double radius) {
    if (!point("a", a) || !point("b", b)) return;
    const double length = (b - a).norm();
    if (!(length >= kMinSegment)) {
      fail(Problem::kModel, "a and b must be distinct points (|b - a| = " + fmt(length) + " < 1e-9 m)");
      return;
    }
    positive("radius", radius);
  }

  void operator()(const Sphere& s) {
    if (point("center", s.center)) positive("radius", s.radius);
  }
  void operator()(const Box& b) {
    if (!point("center", b.center) || !positive("half_extents", b.half_extents)) return;
    if (!b.rotation.allFinite()) {
      fail(Problem::kDomain, "rotation is not finite");
      return;
    }
    const double err = lie::rotation_error(b.rotation);
    if (!(err <= lie::kDefaultTolerance)) {
      fail(Problem::kDomain, "rotation is not a rotation (|R^T R - I|, |det R - 1| = " + fmt(err) + " > 1e-6)");
    }
  }
  void operator()(const Capsule& c) { segment(c.a, c.b, c.radius); }
  void operator()(const Cylinder& c) { segment(c.a, c.b, c.radius); }
  void operator()(const Plane& p) {
    if (!point("point", p.point)) return;
    if (!p.normal.allFinite()) {
      fail(Problem::kDomain, "normal is not finite (" + fmt(p.normal) + ")");
      return;
    }
    if (!(p.normal.cwiseAbs().maxCoeff() > 0.0)) fail(Problem::kModel, "normal must be non-zero");
  }
};

}  // namespace

Problem find_problem(const Obstacle& o, std::string& what) {
  Checker check{what};
  std::visit(check, o);
  return check.found;
}

Obstacle canonical(const Obstacle& o) noexcept {
  Obstacle out = o;
  if (Plane* p = std::get_if<Plane>(&out)) {
    // scaled by its largest entry first, so neither a 1e-300 nor a 1e300 normal under- or overflows its norm
    p->normal /= p->normal.cwiseAbs().maxCoeff();
    p->normal.normalize();
  } else if (Box* b = std::get_if<Box>(&out)) {
    // the nearest rotation (U V^T of the SVD): within 1e-6 of one is accepted, so the box coordinates R^T (x - c)
    // would otherwise be off by up to 1e-6 of the distance and |gradient| off 1 by as much. An exact rotation (to
    // rounding) is kept bit for bit.
    if (lie::rotation_error(b->rotation) > 1e-15) {
      const Eigen::JacobiSVD<Eigen::Matrix3d> svd(b->rotation, Eigen::ComputeFullU | Eigen::ComputeFullV);
      b->rotation = svd.matrixU() * svd.matrixV().transpose();
    }
  }
  return out;
}

void throw_problem(Problem p, const std::string& message) {
  if (p == Problem::kDomain) throw DomainError(message);
  throw ModelError(message);
}

double checked_margin(double margin, const std::string& where) {
  if (!std::isfinite(margin)) throw DomainError(where + "margin is not finite (" + fmt(margin) + ")");
  if (margin > kMaxExtent) throw DomainError(where + "margin is beyond 1e6 m (" + fmt(margin) + ")");
  if (!(margin >= 0.0)) throw ModelError(where + "margin must be >= 0, got " + fmt(margin));
  return margin;
}

Eigen::Matrix3d rpy_rotation(const Eigen::Vector3d& rpy) noexcept {
  return (Eigen::AngleAxisd(rpy.z(), Eigen::Vector3d::UnitZ()) * Eigen::AngleAxisd(rpy.y(), Eigen::Vector3d::UnitY()) *
          Eigen::AngleAxisd(rpy.x(), Eigen::Vector3d::UnitX()))
      .toRotationMatrix();
}

std::string fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

std::string fmt(const Eigen::Vector3d& v) { return "[" + fmt(v.x()) + ", " + fmt(v.y()) + ", " + fmt(v.z()) + "]"; }

}  // namespace detail
}  // namespace liesvf
