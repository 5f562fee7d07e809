#pragma once
// A learned field composed with obstacle avoidance by dynamical-system modulation (Khansari-Zadeh & Billard 2012;
// Huber, Billard & Slotine 2019), in task space: the tool point's velocity is modulated near the obstacles of a
// Scene, the rest of the velocity (SE3's, SE2's rotation rate) is the learned field's (docs/composition.md).
//
// For every obstacle k within `influence` of the tool point, with clearance d_k = sd_k(p) - margin - tool_radius
// and unit normal n_k (the distance's gradient, projected on the directions the tool can move: the plane for SE2,
// the tangent plane for S2), the velocity v of the position part is changed, obstacle after obstacle, by
//   v <- v - w_k a_k n_k      where a_k = n_k . v < 0 (moving towards obstacle k; else v is left alone),
//   w_k = omega_k (1 - d_k / influence)^2   (1 on the boundary, 0 at `influence`; d_k < 0 counts as 0),
//   omega_k = prod_{i != k} d_i / (d_i + d_k)   over the obstacles within influence (1 on k's own boundary, 0 on
//                                               another's: there only that obstacle's modulation acts).
// What this gives (docs/composition.md states where it does not hold):
// - Impenetrable: on obstacle k's boundary (d_k = 0) the velocity towards it is removed exactly, n_k . v >= 0.
// - The target is kept: beyond `influence` of every obstacle the velocity is the learned field's, exactly, so a
//   target with clearance >= influence keeps the field's exact stability there (target_clearance()).
// - Continuous in the pose wherever the normals are (the change vanishes as a_k -> 0 and as d_k -> influence).
// - No speed is added: |v| never grows (each change removes part of an inward normal component).
//
// S2: the scene lives in the sphere's ambient space (a sphere obstacle of radius r centred on the unit sphere
// forbids the cap of angular radius 2 asin(r / 2) around its centre; a plane cuts off a cap).
// SO2, SO3 have no position: a ModelError.
#include <Eigen/Core>
#include <cstddef>

#include "liesvf/field/rollout.hpp"
#include "liesvf/field/vector_field.hpp"
#include "liesvf/scene/scene.hpp"

namespace liesvf {

struct ModulationOptions {
  double tool_radius = 0.0;  ///< the tool point's radius (m), kept free besides the scene's margin, >= 0
  double influence = 0.1;    ///< clearance (m) beyond which the learned field is unchanged, > 0
};

class ModulatedField {
 public:
  /// At most this many obstacles (the nearest) take part at one pose; an obstacle whose boundary the tool point is
  /// on is always the nearest, so impenetrability does not depend on it.
  static constexpr int kMaxActive = 16;

  /// Throws ModelError for SO2 / SO3 fields and for a target whose clearance is <= 0 (inside an obstacle or its
  /// margin, naming it); DomainError for a tool radius that is negative or not finite, or an influence that is not
  /// finite and > 0.
  ModulatedField(VectorField field, Scene scene, ModulationOptions options = {});

  const VectorField& field() const noexcept { return field_; }
  const Scene& scene() const noexcept { return scene_; }
  const ModulationOptions& options() const noexcept { return options_; }

  /// The tool point's clearance at a pose: min_k sd_k(p) - margin - tool_radius (+inf for an empty scene).
  /// Throws as VectorField::velocity does for a bad pose.
  double clearance(const VectorField::PoseRef& pose) const;
  /// clearance() of the field's target.
  double target_clearance() const noexcept { return target_clearance_; }
  /// A target's clearance; ShapeError / DomainError for a bad pose, ModelError (naming the nearest obstacle; `what`
  /// names the target) if it is <= 0: the target lies inside an obstacle or its margin and cannot be reached.
  double check_target(const VectorField::PoseRef& target, const char* what = "the target") const;

  /// The learned field's velocity at a pose, modulated (the target: the field's, or one given: a ModelError if its
  /// clearance is <= 0, as in the constructor).
  VectorField::Vector velocity(VectorField::Workspace& ws, const VectorField::PoseRef& pose) const;
  VectorField::Vector velocity(VectorField::Workspace& ws, const VectorField::PoseRef& pose,
                               const VectorField::PoseRef& target) const;

  /// Modulates a velocity `v` of the field's group at `pose` in place; returns the clearance there. Real-time safe:
  /// noexcept, allocation-free, no checks (the pose must be valid and v finite; a non-finite pose gives NaN).
  double modulate(const VectorField::PoseRef& pose, VectorField::Vector& v) const noexcept;
  /// clearance() without the checks: noexcept, allocation-free (NaN for a non-finite pose).
  double unchecked_clearance(const VectorField::PoseRef& pose) const noexcept;

  /// VectorField::rollout of the modulated field; the result's min_clearance holds the least clearance met on each
  /// start's path (the start included). Starts may lie inside obstacles (their clearance < 0 is reported). A target
  /// given is checked as in the constructor.
  RolloutResult rollout(const double* poses, std::size_t batch, const RolloutOptions& opt) const;
  RolloutResult rollout(const double* poses, std::size_t batch, const RolloutOptions& opt,
                        const VectorField::PoseRef& target) const;

 private:
  VectorField field_;
  Scene scene_;
  ModulationOptions options_;
  double target_clearance_ = 0.0;
};

}  // namespace liesvf
