// Scene::from_urdf_file / from_urdf_string: a URDF's <collision> boxes, spheres and cylinders placed in the root
// link's frame (every joint at zero), parsed by urdfdom behind the robot loader's pre-checks (io/urdf_parse.hpp).
#include <Eigen/Geometry>
#include <set>
#include <string>
#include <urdf_model/model.h>
#include <vector>

#include "../io/text_file.hpp"
#include "../io/urdf_parse.hpp"
#include "checks.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/scene/scene.hpp"

namespace liesvf {
namespace {

// A frame in the root link's frame: x_root = R x + p.
struct Frame {
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d p = Eigen::Vector3d::Zero();
};

// urdfdom stores an origin's rpy as the quaternion of Rz(yaw) Ry(pitch) Rx(roll).
Frame compose(const Frame& parent, const urdf::Pose& o, const std::string& what) {
  const Eigen::Vector3d p(o.position.x, o.position.y, o.position.z);
  const Eigen::Quaterniond q(o.rotation.w, o.rotation.x, o.rotation.y, o.rotation.z);
  if (!p.allFinite() || !q.coeffs().allFinite()) throw DomainError(what + ": non-finite origin");
  if (q.norm() < 0.5) throw ModelError(what + ": degenerate origin rotation");
  return Frame{parent.R * q.normalized().toRotationMatrix(), parent.R * p + parent.p};
}

// The obstacle of one <collision> of a link whose frame is `link` (errors: `what` = "URDF ...: link 'l', collision 0").
Obstacle collision_obstacle(const urdf::Collision& c, const Frame& link, const std::string& what) {
  if (!c.geometry) throw ModelError(what + ": no geometry");
  const Frame f = compose(link, c.origin, what);
  switch (c.geometry->type) {
    case urdf::Geometry::SPHERE: {
      const auto& s = static_cast<const urdf::Sphere&>(*c.geometry);
      return Sphere{f.p, s.radius};
    }
    case urdf::Geometry::BOX: {
      const auto& b = static_cast<const urdf::Box&>(*c.geometry);
      const Eigen::Vector3d size(b.dim.x, b.dim.y, b.dim.z);
      if (!(size.minCoeff() > 0.0)) throw ModelError(what + " (box): size must be > 0, got " + detail::fmt(size));
      return Box{f.p, 0.5 * size, f.R};
    }
    case urdf::Geometry::CYLINDER: {
      // URDF: along the local z axis, centred at the collision origin
      const auto& cyl = static_cast<const urdf::Cylinder&>(*c.geometry);
      if (!(cyl.length > 0.0)) {
        throw ModelError(what + " (cylinder): length must be > 0, got " + detail::fmt(cyl.length));
      }
      const Eigen::Vector3d half = f.R.col(2) * (0.5 * cyl.length);
      return Cylinder{f.p - half, f.p + half, cyl.radius};
    }
    case urdf::Geometry::MESH: {
      const auto& m = static_cast<const urdf::Mesh&>(*c.geometry);
      throw ModelError(what + ": a mesh ('" + m.filename +
                       "'); scenes take box, sphere and cylinder collisions only (replace it by primitives)");
    }
    default:
      throw ModelError(what + ": unknown geometry type");
  }
}

Scene read_urdf(const std::string& xml, const std::string& source, double margin) {
  const std::string where = "URDF " + source + ": ";
  const double checked_margin = detail::checked_margin(margin, where);
  const urdf::ModelInterfaceSharedPtr model = detail::parse_urdf_checked(xml, where);
  const detail::CutLinkGraph cut_on_exit{model};
  const urdf::LinkConstSharedPtr root = model->getRoot();
  if (!root) throw ModelError(where + "no root link");

  // Depth first from the root, each link's frame the parent's composed with the joint origin (the joint at zero).
  struct Pending {
    urdf::LinkConstSharedPtr link;
    Frame frame;
  };
  std::vector<Pending> stack{{root, Frame{}}};
  std::set<std::string> visited;
  std::vector<Obstacle> obstacles;
  while (!stack.empty()) {
    const Pending item = stack.back();
    stack.pop_back();
    const std::string& name = item.link->name;
    // urdfdom accepts a link with two parent joints (the graph then has a cycle); its place would be ambiguous
    if (!visited.insert(name).second) {
      throw ModelError(where + "link '" + name + "' is reached twice from the root (two parent joints: a cycle)");
    }
    for (std::size_t k = 0; k < item.link->collision_array.size(); ++k) {
      const urdf::CollisionSharedPtr& c = item.link->collision_array[k];
      const std::string what = where + "link '" + name + "', collision " + std::to_string(k);
      if (!c) throw ModelError(what + ": empty");
      const Obstacle o = collision_obstacle(*c, item.frame, what);
      std::string problem;
      const detail::Problem p = detail::find_problem(o, problem);
      if (p != detail::Problem::kNone) {
        detail::throw_problem(p, what + " (" + obstacle_type_name(o) + "): " + problem);
      }
      obstacles.push_back(o);
    }
    // pushed last to first, so the children are visited in urdfdom's order (by joint name: it keeps joints in a map)
    for (auto it = item.link->child_joints.rbegin(); it != item.link->child_joints.rend(); ++it) {
      const urdf::JointSharedPtr& joint = *it;
      const urdf::LinkConstSharedPtr child = model->getLink(joint->child_link_name);
      if (!child) throw ModelError(where + "joint '" + joint->name + "' has an unknown child link");
      const std::string what = where + "joint '" + joint->name + "'";
      stack.push_back({child, compose(item.frame, joint->parent_to_joint_origin_transform, what)});
    }
  }
  for (const auto& named : model->links_) {
    if (!visited.count(named.first)) {
      throw ModelError(where + "link '" + named.first + "' is not reachable from the root link '" + root->name +
                       "' (the graph has a cycle)");
    }
  }
  return Scene(std::move(obstacles), checked_margin);
}

}  // namespace

Scene Scene::from_urdf_file(const std::string& path, double margin) {
  return read_urdf(detail::read_text_file(path, "URDF"), "'" + path + "'", margin);
}

Scene Scene::from_urdf_string(const std::string& xml, double margin) { return read_urdf(xml, "(string)", margin); }

}  // namespace liesvf
