#pragma once
// Internal (not installed): the integrator behind VectorField::rollout and ModulatedField::rollout (rollout.cpp).
#include <Eigen/Core>
#include <cstddef>

#include "field_model.hpp"
#include "liesvf/field/rollout.hpp"

namespace liesvf {

class ModulatedField;

namespace detail {

/// Integrates a batch of starts of `field` (its model m, the target's frame) as rollout.hpp states; with a
/// `modulation`, each velocity is modulated at its pose and the least clearance per start recorded.
RolloutResult rollout_batch(const VectorField& field, const FieldModel& m, const Frame& frame,
                            const Eigen::MatrixXd& target, const double* poses, std::size_t batch,
                            const RolloutOptions& opt, const ModulatedField* modulation);

}  // namespace detail
}  // namespace liesvf
