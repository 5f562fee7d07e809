#pragma once
// Internal (not installed): the chart of a field and its differential (docs/conventions.md, "The chart of a stable
// field"), and the validation of poses, done without throwing for the real-time path (chart.cpp).
#include <string>

#include "field_model.hpp"

namespace liesvf::detail {

// validation that does not throw (for the real-time path); the throwing API turns the result into an exception

enum class Fault { None, Shape, NonFinite, Domain };

struct Check {
  Fault fault = Fault::None;
  double error = 0;  // the deviation, for Fault::Domain
};

Check check_pose(const FieldModel& m, const PoseRef& x) noexcept;
/// Throws ShapeError / DomainError for a failed check (nothing for Fault::None); `what` names the argument.
void throw_if_bad(const FieldModel& m, const Check& c, const std::string& what);

/// The goal, pre-digested for the chart (no checks).
Frame make_frame(const FieldModel& m, const PoseRef& t) noexcept;
/// The throwing API's caller-supplied target: validated, then make_frame.
Frame checked_frame(const FieldModel& m, const PoseRef& target);

// z = chart(x) (docs/conventions.md, "The chart of a stable field").
void chart_impl(const FieldModel& m, const PoseRef& x, const Frame& f, Vector& z) noexcept;
// The inverse chart differential: chart velocity z_dot -> public velocity (docs/conventions.md).
void differential_impl(const FieldModel& m, const Frame& f, const Vector& z, const Vector& zd, Vector& v) noexcept;

}  // namespace liesvf::detail
