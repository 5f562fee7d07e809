#pragma once
// urdfdom parsing behind liesvf's pre-checks, shared by the robot loader (control) and the scene's URDF loader.
#include <string>
#include <urdf_model/model.h>
#include <urdf_world/types.h>  // ModelInterfaceSharedPtr

namespace liesvf {
namespace detail {

/// urdfdom's model of `xml`. Before urdfdom sees the text it is refused for what urdfdom handles badly (nesting
/// deeper than 128 elements: quadratic parse time; every link the child of a joint: urdfdom leaks the cyclic link
/// graph it built). FormatError "<where>not valid URDF: <urdfdom's errors>" (where: e.g. "URDF 'a.urdf': ").
/// Hold a CutLinkGraph on the result for as long as it is used.
urdf::ModelInterfaceSharedPtr parse_urdf_checked(const std::string& xml, const std::string& where);

/// urdfdom's links own their children and parent joint through shared pointers; a graph with a cycle (which it
/// accepts when there is still a root) would never be freed. This cuts every link's pointers when it goes out of
/// scope.
struct CutLinkGraph {
  const urdf::ModelInterfaceSharedPtr& model;
  ~CutLinkGraph() {
    if (!model) return;
    for (auto& named : model->links_) {
      named.second->child_links.clear();
      named.second->child_joints.clear();
      named.second->parent_joint.reset();
    }
  }
};

}  // namespace detail
}  // namespace liesvf
