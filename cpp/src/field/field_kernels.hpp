#pragma once
// Internal (not installed): detail::FieldKernels, the evaluation kernels of a field (a friend of
// VectorField::Workspace, whose scratch memory they use): allocation-free and exception-free, except the loader
// build(). Each group of members is defined in its own source:
//   evaluator.cpp   size_workspace, fits       the Workspace's layout
//   simd_gemm.cpp   gemm                       Y = W X for the MLP (with simd_kernels.cpp: all SIMD code)
//   euler_flow.cpp  mlp, h, flow, inverse_flow the Euler flow (F and F^-1 dispatch spline files to SplineKernels)
//   latent.cpp      speed_factor, chart_velocity, velocity, latent   the latent dynamics
//   loader.cpp      build                      a validated FieldModel from a file's tensors
#include <Eigen/Core>
#include <cstddef>
#include <memory>

#include "field_model.hpp"
#include "liesvf/field/safetensors.hpp"

namespace liesvf::detail {

struct FieldKernels {
  using Workspace = VectorField::Workspace;

  // --- the workspace (evaluator.cpp)
  static void size_workspace(const FieldModel& m, Workspace& ws);
  static bool fits(const FieldModel& m, const Workspace& ws) noexcept;

  // --- the latent dynamics (latent.cpp)
  // s(w) = exp(mid + half tanh(n(w))) in speed_range; 1 without a speed factor.
  static double speed_factor(const FieldModel& m, Workspace& ws, const Vector& w) noexcept;

  // --- the MLP's dense products (simd_gemm.cpp)
  // Y[:, 0:cols] = W X[:, 0:cols], W = m.W[layer].
  static void gemm(int cols, const FieldModel& m, std::size_t layer, const double* X, Eigen::Index ldx, double* Y,
                   Eigen::Index ldy, bool reverse) noexcept;

  // --- the Euler flow (euler_flow.cpp)
  // N(u), and into *gn its Jacobian dN/du.
  static void mlp(const FieldModel& m, Workspace& ws, const Vector& u, Vector& n, Matrix* gn) noexcept;
  // h(u) = alpha(u) psi(u), and into *gh its Jacobian; false on or outside the domain's boundary.
  static bool h(const FieldModel& m, Workspace& ws, const Vector& u, Vector& hv, Matrix* gh) noexcept;
  // F(u) and J_F (either flow).
  static void flow(const FieldModel& m, Workspace& ws, const Vector& u0, Vector& f, Matrix* J) noexcept;
  // F^-1(f) (either flow; false: the Euler fixed-point iteration did not converge).
  static bool inverse_flow(const FieldModel& m, Workspace& ws, const Vector& f, double tol, int max_iter,
                           Vector& out) noexcept;

  // --- the latent dynamics, continued (latent.cpp)
  // z_dot = -D J_F(u)^-1 s sigma K (F(u) - F(0)), u = D^-1 z.
  static void chart_velocity(const FieldModel& m, Workspace& ws, const Vector& z, Vector& zd) noexcept;
  // The public velocity at pose x towards the goal fr.
  static void velocity(const FieldModel& m, Workspace& ws, const PoseRef& x, const Frame& fr, Vector& v) noexcept;
  // y - y* = D (F(u) - F(0)) at pose x.
  static void latent(const FieldModel& m, Workspace& ws, const PoseRef& x, const Frame& fr, Vector& y) noexcept;

  // --- loading (loader.cpp): throws ModelError for anything that is not a valid field file
  static std::shared_ptr<const FieldModel> build(const SafeTensors& st);
};

}  // namespace liesvf::detail
