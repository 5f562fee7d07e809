// The chart of a field, its differential and the validation of poses: see chart.hpp and docs/conventions.md
// ("The chart of a stable field", "Poses, frames and velocities").
#include "chart.hpp"

#include <cmath>
#include <sstream>

#include "liesvf/errors.hpp"
#include "liesvf/lie/lie.hpp"

namespace liesvf::detail {

// ---------------------------------------------------------------------------------------------------------------
// validation that does not throw (for the real-time path); the throwing API turns the result into an exception

Check check_pose(const FieldModel& m, const PoseRef& x) noexcept {
  if (x.rows() != m.rows || x.cols() != m.cols) return {Fault::Shape, 0};
  if (!lie::all_finite(x)) return {Fault::NonFinite, 0};
  double err = 0;
  switch (m.group) {
    case Group::SO2: err = lie::rotation_error(Eigen::Matrix2d(x.topLeftCorner<2, 2>())); break;
    case Group::SO3: err = lie::rotation_error(Eigen::Matrix3d(x.topLeftCorner<3, 3>())); break;
    case Group::SE2: err = lie::rigid_error(Eigen::Matrix3d(x.topLeftCorner<3, 3>())); break;
    case Group::SE3: err = lie::rigid_error(Eigen::Matrix4d(x.topLeftCorner<4, 4>())); break;
    case Group::S2: err = std::abs(Eigen::Vector3d(x.col(0)).norm() - 1.0); break;
  }
  if (!(err <= lie::kDefaultTolerance)) return {Fault::Domain, err};
  return {};
}

namespace {
const char* domain_property(Group g) {
  switch (g) {
    case Group::SO2:
    case Group::SO3: return "not a rotation (|R^T R - I|, |det R - 1|)";
    case Group::SE2:
    case Group::SE3: return "not a rigid transform (rotation block or bottom row)";
    case Group::S2: return "not a unit vector (||x| - 1|)";
  }
  return "invalid";
}
}  // namespace

void throw_if_bad(const FieldModel& m, const Check& c, const std::string& what) {
  switch (c.fault) {
    case Fault::None: return;
    case Fault::Shape: {
      std::ostringstream os;
      os << what << ": a " << group_name(m.group) << " pose must be " << m.rows << "x" << m.cols;
      throw ShapeError(os.str());
    }
    case Fault::NonFinite: throw DomainError(what + ": contains NaN or inf");
    case Fault::Domain: {
      std::ostringstream os;
      os << what << ": " << domain_property(m.group) << " (error " << c.error << " > tolerance "
         << lie::kDefaultTolerance << ")";
      throw DomainError(os.str());
    }
  }
}

Frame checked_frame(const FieldModel& m, const PoseRef& target) {
  throw_if_bad(m, check_pose(m, target), "target");
  return make_frame(m, target);
}

// ---------------------------------------------------------------------------------------------------------------
// the chart and its differential

Frame make_frame(const FieldModel& m, const PoseRef& t) noexcept {
  Frame f;
  switch (m.group) {
    case Group::SO2: f.R.topLeftCorner<2, 2>() = t.topLeftCorner<2, 2>(); break;
    case Group::SO3: f.R = t.topLeftCorner<3, 3>(); break;
    case Group::SE2:
      f.R.topLeftCorner<2, 2>() = t.topLeftCorner<2, 2>();
      f.p.head<2>() = t.block<2, 1>(0, 2);
      break;
    case Group::SE3:
      f.R = t.topLeftCorner<3, 3>();
      f.p = t.block<3, 1>(0, 3);
      break;
    case Group::S2:
      f.p = t.col(0).head<3>();
      f.R = s2::base_rotation(f.p);
      break;
  }
  return f;
}

// z = chart(x) (docs/conventions.md, "The chart of a stable field").
void chart_impl(const FieldModel& m, const PoseRef& x, const Frame& f, Vector& z) noexcept {
  z.resize(m.d);
  switch (m.group) {
    case Group::SO2: {
      const Eigen::Matrix2d rel = f.R.topLeftCorner<2, 2>().transpose() * x.topLeftCorner<2, 2>();
      z(0) = so2::log(rel);
      break;
    }
    case Group::SO3: {
      const Eigen::Matrix3d rel = f.R.transpose() * x.topLeftCorner<3, 3>();
      z = so3::log(rel);
      break;
    }
    case Group::SE2: {
      const Eigen::Matrix2d RT = f.R.topLeftCorner<2, 2>().transpose();
      z.head<2>() = RT * (x.block<2, 1>(0, 2) - f.p.head<2>());
      const Eigen::Matrix2d rel = RT * x.topLeftCorner<2, 2>();
      z(2) = so2::log(rel);
      break;
    }
    case Group::SE3: {
      z.head<3>() = f.R.transpose() * (x.block<3, 1>(0, 3) - f.p);
      const Eigen::Matrix3d rel = f.R.transpose() * x.topLeftCorner<3, 3>();
      z.tail<3>() = so3::log(rel);
      break;
    }
    case Group::S2: {
      const Eigen::Vector3d p = x.col(0).head<3>();
      z = s2::log(p, f.p);
      break;
    }
  }
}

// The inverse chart differential: chart velocity z_dot -> public velocity (docs/conventions.md).
void differential_impl(const FieldModel& m, const Frame& f, const Vector& z, const Vector& zd, Vector& v) noexcept {
  v.resize(m.m);
  switch (m.group) {
    case Group::SO2: v(0) = zd(0); break;
    case Group::SO3: {
      const Eigen::Vector3d zr = z.head<3>();
      v = f.R * (so3::left_jacobian(zr) * zd.head<3>());
      break;
    }
    case Group::SE2:
      v.head<2>() = f.R.topLeftCorner<2, 2>() * zd.head<2>();
      v(2) = zd(2);
      break;
    case Group::SE3: {
      const Eigen::Vector3d zr = z.tail<3>();
      v.head<3>() = f.R * zd.head<3>();
      v.tail<3>() = f.R * (so3::left_jacobian(zr) * zd.tail<3>());
      break;
    }
    case Group::S2: {
      const Eigen::Vector2d zz = z.head<2>();
      v = f.R * (s2::exp_derivative(zz) * zd.head<2>());
      break;
    }
  }
}

}  // namespace liesvf::detail
