// The group table: each group's sizes (d, m, np, pose shape) and L_alpha, and its name (field_model.hpp,
// cpp/include/liesvf/field/vector_field.hpp).
#include <string>

#include "field_model.hpp"
#include "liesvf/errors.hpp"

namespace liesvf {

namespace detail {

GroupInfo info(Group g) {
  switch (g) {
    case Group::SO2: return {1, 1, 0, 2, 2, 2.0};
    case Group::SO3: return {3, 3, 0, 3, 3, 2.0};
    case Group::SE2: return {3, 3, 2, 3, 3, 4.0};
    case Group::SE3: return {6, 6, 3, 4, 4, 6.0};
    case Group::S2: return {2, 3, 0, 3, 1, 2.0};
  }
  return {1, 1, 0, 2, 2, 2.0};
}

}  // namespace detail

const char* group_name(Group g) noexcept {
  switch (g) {
    case Group::SO2: return "SO2";
    case Group::SO3: return "SO3";
    case Group::SE2: return "SE2";
    case Group::SE3: return "SE3";
    case Group::S2: return "S2";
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
