// The group table: each group's sizes (d, m, np, pose shape) and L_alpha, and its name (field_model.hpp,
// cpp/include/liesvf/field/vector_field.hpp). Names and sizes come from the Lie structs (lie::SO3, ...).
#include <string>

#include "field_model.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/lie/lie.hpp"

namespace liesvf {

namespace detail {

namespace {
// A matrix group's sizes from its Lie struct (liesvf/lie/group_base.hpp); the velocity is a twist (m = d).
template <class G>
GroupInfo matrix_group(double lipschitz_alpha) {
  return {G::kDof, G::kDof, G::kPosDof, G::kPoseRows, G::kPoseRows, lipschitz_alpha};
}
}  // namespace

// L_alpha is the field's (the chart's alpha, docs/conventions.md); the sizes are the Lie layer's.
GroupInfo info(Group g) {
  switch (g) {
    case Group::SO2: return matrix_group<lie::SO2>(2.0);
    case Group::SO3: return matrix_group<lie::SO3>(2.0);
    case Group::SE2: return matrix_group<lie::SE2>(4.0);
    case Group::SE3: return matrix_group<lie::SE3>(6.0);
    case Group::S2: return {lie::S2::kDof, lie::S2::kAmbientDim, 0, lie::S2::kAmbientDim, 1, 2.0};
  }
  return matrix_group<lie::SO2>(2.0);
}

}  // namespace detail

const char* group_name(Group g) noexcept {
  switch (g) {
    case Group::SO2: return lie::SO2::kName;
    case Group::SO3: return lie::SO3::kName;
    case Group::SE2: return lie::SE2::kName;
    case Group::SE3: return lie::SE3::kName;
    case Group::S2: return lie::S2::kName;
  }
  return "?";
}

GroupFacts group_facts(Group g) noexcept {
  const detail::GroupInfo i = detail::info(g);
  return {i.d, i.m, i.np, i.rows, i.cols, i.lipschitz_alpha};
}

Group group_from_name(const std::string& name) {
  for (Group g : kGroups)
    if (name == group_name(g)) return g;
  throw ModelError("unknown group '" + name + "' (expected SO2, SO3, SE2, SE3 or S2)");
}

}  // namespace liesvf
