#pragma once
// A learned stable vector field on SO(2), SO(3), SE(2), SE(3) or S2, read from the safetensors file written by
// liesvf.models.StableVectorField.export (python). The math is docs/conventions.md ("The chart of a stable
// field", "The bounded flow and the field", "The spline coupling flow", "Weight files"), evaluated exactly as the
// torch model does:
//
//   x --chart--> z --D^-1--> u --F--> F(u),  latent y - y* = D (F(u) - F(0)),  potential 1/2 |y - y*|^2,
//   z_dot = -D J_F(u)^-1 sigma K (F(u) - F(0))  --chart differential-->  public velocity (table "Poses, frames
//   and velocities": SO3 omega_world, SE3 [p_dot; omega_world], S2 an ambient tangent 3-vector, ...),
//
// i.e. the latent dynamics y_dot = -s(y) sigma(y) K (y - y*): K = diag(latent_rates()) (kappa I in the paper),
// sigma(y) = (1 + |K (y - y*)|^2 / v^2)^-1/2 a speed limit v (latent_speed(); sigma = 1 when the file has none),
// s(y) in speed_range() a learned speed factor (format_version 3, tensors speed.*; s = 1 when the file has none).
//
// F is one of two flows (flow_type()), both with J_F in closed form (no autograd):
// - Euler (format_version 1): K Euler steps u <- u + dt h(u), h = alpha psi; F(0) = 0 exactly, so y* = 0.
// - Spline (format_version 2, metadata flow = spline): flow_layers() one-coordinate spline coupling layers of
//   spline_bins() bins, inverted exactly; y* = D F(0) is in general not 0. For these files steps(), dt(),
//   psi_scale(), gamma() and lipschitz_alpha() are 0 (Euler quantities) and hidden() is the widths of every
//   layer's conditioner network.
// conditioning() gives certified bounds on J_F over the whole domain for either flow.
//
// Pinocchio-style split: VectorField is the immutable model (cheap to copy, the weights are shared, safe to
// use from many threads); VectorField::Workspace is the mutable scratch memory of one thread. Every evaluation
// with a Workspace allocates nothing: tangent-sized results use Vector / Matrix, whose storage is inline (at
// most 6 entries / 6x6). The evaluation functions validate their input and throw ShapeError (wrong pose
// shape) or DomainError (NaN/inf, a non-orthonormal rotation, a non-unit S2 point, a bad homogeneous row;
// tolerance lie::kDefaultTolerance); the SE3 TaskSpaceField adapter (liesvf/field/task_adapters.hpp) returns
// false instead of throwing.
//
// Poses are Eigen matrices of the group's shape (SO2 2x2, SO3 3x3, SE2 3x3, SE3 4x4, S2 a 3x1 column), passed
// as Eigen::Ref<const Eigen::MatrixXd>: a column-major matrix (Matrix4d, MatrixXd, Vector3d) binds without a
// copy; a row-major one would be copied (and allocate).
#include <Eigen/Core>
#include <array>
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "liesvf/field/rollout.hpp"

namespace liesvf {

enum class Group { SO2, SO3, SE2, SE3, S2 };

/// "SO2", "SO3", "SE2", "SE3", "S2".
const char* group_name(Group g) noexcept;
/// Inverse of group_name (exact spelling); throws ModelError for anything else.
Group group_from_name(const std::string& name);
/// Every group, in the order of the enum.
constexpr Group kGroups[] = {Group::SO2, Group::SO3, Group::SE2, Group::SE3, Group::S2};

/// A group's facts as the field layer uses them (docs/conventions.md), written once here and exported to Python
/// (liesvf.groups): the chart (tangent) dimension d, the public velocity dimension m, the number of position
/// coordinates (the workspace box; 0 for rotation-only groups), the pose's shape (S2: a 3 x 1 unit vector) and
/// L_alpha = sup over the chart box of alpha(u) + |u| |grad alpha(u)| (the Euler flow's certificate).
struct GroupFacts {
  int tangent_dim, velocity_dim, position_dim, pose_rows, pose_cols;
  double lipschitz_alpha;
};
GroupFacts group_facts(Group g) noexcept;

/// The certificate's bound on dt Lip(h) (docs/conventions.md): every file must satisfy dt s L_alpha <= this.
constexpr double kFieldGammaMax = 0.9;
/// The newest format_version this reader understands: Euler files are written as 1 (2 is also read), spline
/// files must say 2.
constexpr int kFieldFormatVersion = 3;

/// The flow F of a field (docs/conventions.md): K Euler steps of a Lipschitz-capped residual field ("The bounded
/// flow and the field"), or one-coordinate spline coupling layers ("The spline coupling flow").
enum class FlowType { Euler, Spline };

/// Certified bounds on J_F over the whole domain. sigma: its singular values; det: |det J_F|; slope: per Euler
/// step the singular values of I + dt grad h, per spline layer the diagonal slope S'.
/// Euler: slope in [1 - gamma, 1 + gamma], sigma in [(1 - gamma)^K, (1 + gamma)^K], det in [(1 - gamma)^(d K),
/// (1 + gamma)^(d K)] (K = steps). Spline: the certificate of docs/conventions.md, recomputed by the loader and
/// equal to the file's bound_* entries. Products over many layers may underflow to 0 or overflow to inf.
struct ConditioningBounds {
  double slope_min, slope_max, det_min, det_max, sigma_min, sigma_max;
};

namespace detail {
struct FieldModel;     // the immutable data, shared by VectorField copies (cpp/src/field/field_model.hpp)
struct FieldKernels;   // the evaluation kernels (cpp/src/field/field_kernels.hpp)
struct SplineKernels;  // the spline flow's kernels (cpp/src/field/spline_flow.hpp)
}  // namespace detail

class VectorField {
 public:
  static constexpr int kMaxDim = 6;
  /// A tangent- or velocity-sized vector (size dim() or velocity_dim()), stored inline: never allocates.
  using Vector = Eigen::Matrix<double, Eigen::Dynamic, 1, Eigen::ColMajor, kMaxDim, 1>;
  /// A dim() x dim() matrix, stored inline.
  using Matrix = Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::ColMajor, kMaxDim, kMaxDim>;
  using PoseRef = Eigen::Ref<const Eigen::MatrixXd>;
  using VectorRef = Eigen::Ref<const Eigen::VectorXd>;

  /// Scratch memory for one thread (the hidden activations and their Jacobians), sized for one field (or any
  /// field with the same flow type and layer sizes). Not shareable between threads.
  class Workspace {
   public:
    explicit Workspace(const VectorField& field);

   private:
    friend class VectorField;
    friend struct detail::FieldKernels;
    friend struct detail::SplineKernels;
    Workspace() = default;
    // Euler flow (empty for spline files)
    std::vector<Eigen::MatrixXd> jac_;  // hidden layer k: [activation | d activation / d u], [H_k x (d + 1)]
    // spline flow (empty for Euler files; cpp/src/field/spline_flow.hpp)
    std::vector<Eigen::VectorXd> cond_act_;  // tanh activations of conditioner hidden layer k, [H_k]
    Eigen::VectorXd cond_grad_;              // the conditioner's reverse-mode gradient, [max(d - 1, H_k)]
    Eigen::MatrixXd bins_;                   // one layer's per-knot vectors, [(bins + 1) x columns]
    // speed factor (empty without one)
    std::vector<Eigen::VectorXd> speed_act_;  // tanh activations of the speed factor's hidden layer k, [H_k]
  };

  /// Reads and validates a field file. Throws IoError (unreadable), FormatError (not safetensors), ModelError
  /// (not a valid field: missing/extra tensors, inconsistent metadata or shapes, a newer format_version,
  /// non-finite values, an invalid target, or a certificate that does not hold: sigma_max(W) <= 1 + 1e-9 for
  /// every weight matrix (BDCSVD); Euler: dt psi_scale L_alpha <= 0.9 + 1e-12; spline: the bound_* metadata
  /// equal to the recomputed certificate (relative 1e-9), spline_bins in [2, 4096], flow_layers in
  /// [1, 10000], spline_log_slope in [0, 20], conditioner_lipschitz in (0, 1e6], equal latent rates on the
  /// rotation axes when there are >= 2 of them).
  static VectorField load(const std::string& path);
  static VectorField from_bytes(const std::uint8_t* data, std::size_t size);
  static VectorField from_bytes(std::string_view bytes);

  Group group() const noexcept;
  int dim() const noexcept;           ///< tangent dimension d: SO2 1, SO3 3, SE2 3, SE3 6, S2 2
  int velocity_dim() const noexcept;  ///< m: SO2 1, SO3 3, SE2 3, SE3 6, S2 3
  int position_dim() const noexcept;  ///< number of workspace-box coordinates: SE2 2, SE3 3, else 0
  int pose_rows() const noexcept;
  int pose_cols() const noexcept;     ///< 1 for S2
  /// The stored goal, pose_rows() x pose_cols().
  const Eigen::MatrixXd& target() const noexcept;
  FlowType flow_type() const noexcept;
  int flow_layers() const noexcept;  ///< spline: the number of coupling layers L; Euler: steps()
  int spline_bins() const noexcept;  ///< spline: the bins K of every spline; Euler: 0
  /// Certified bounds on J_F over the whole domain (see ConditioningBounds).
  const ConditioningBounds& conditioning() const noexcept;
  int steps() const noexcept;   ///< Euler steps K (0 for spline files)
  double dt() const noexcept;   ///< 1 / steps() (0 for spline files)
  /// Hidden widths: Euler, of psi (hidden().size() + 1 layers); spline, of every layer's conditioner
  /// (hidden().size() + 1 layers; empty for SO2, which has none).
  const std::vector<int>& hidden() const noexcept;
  /// The slowest latent rate min_i K_i (the convergence-rate bound; K = kappa * I for the paper's field).
  double kappa() const noexcept;
  /// K (d): y_dot = -sigma(y) K (y - y*), one rate per latent axis.
  const Vector& latent_rates() const noexcept;
  /// v of sigma(y) = (1 + |K (y - y*)|^2 / v^2)^-1/2 (the latent speed limit); +inf when the file has none
  /// (sigma = 1).
  double latent_speed() const noexcept;
  /// Whether the latent dynamics carry a learned speed factor s(y) (y_dot = -s(y) sigma(y) K (y - y*)).
  bool has_speed_factor() const noexcept;
  /// [s_min, s_max], the certified range of s(y); {1, 1} without a speed factor.
  const std::array<double, 2>& speed_range() const noexcept;
  double psi_scale() const noexcept;  ///< s (0 for spline files)
  double gamma() const noexcept;      ///< dt s L_alpha (the certified bound on dt Lip(h); 0 for spline files)
  double lipschitz_alpha() const noexcept;  ///< L_alpha (0 for spline files)
  const Vector& chart_scale() const noexcept;  ///< the diagonal of D
  const std::map<std::string, std::string>& metadata() const noexcept;

  // --- on poses (target: the stored one, or a caller-supplied goal of the same shape) ----------------------
  /// z = chart(x) (chart units: metres, radians).
  Vector chart(const PoseRef& pose) const;
  Vector chart(const PoseRef& pose, const PoseRef& target) const;
  /// y - y* = D (F(D^-1 z) - F(0)), z = chart(x): 0 at the target (exactly where z is exactly 0).
  Vector latent(Workspace& ws, const PoseRef& pose) const;
  Vector latent(Workspace& ws, const PoseRef& pose, const PoseRef& target) const;
  /// 1/2 |y - y*|^2: a Lyapunov function, d/dt potential = -sigma (y - y*)^T K (y - y*) <= -2 sigma kappa()
  /// potential along the field.
  double potential(Workspace& ws, const PoseRef& pose) const;
  double potential(Workspace& ws, const PoseRef& pose, const PoseRef& target) const;
  /// The public velocity (velocity_dim()).
  Vector velocity(Workspace& ws, const PoseRef& pose) const;
  Vector velocity(Workspace& ws, const PoseRef& pose, const PoseRef& target) const;
  /// J_F at u = D^-1 chart(x): d x d, in normalised coordinates.
  Matrix flow_jacobian(Workspace& ws, const PoseRef& pose) const;
  Matrix flow_jacobian(Workspace& ws, const PoseRef& pose, const PoseRef& target) const;

  // --- in chart / normalised coordinates ----------------------------------------------------------------
  /// z_dot = -D J_F(u)^-1 sigma K (F(u) - F(0)), u = D^-1 z. Throws ShapeError / DomainError (non-finite z).
  Vector chart_velocity(Workspace& ws, const VectorRef& z) const;
  /// F(u), and J_F(u) into *jacobian when given.
  Vector flow(Workspace& ws, const VectorRef& u, Matrix* jacobian = nullptr) const;
  /// F^-1(f). Euler: per step (last first), the fixed point of u = u_next - dt h(u), a contraction of modulus
  /// <= gamma < 1, iterated until the update is <= tol max(1, |u|_inf) (at most max_iter times per step).
  /// Spline: exact (per layer, last first: the bin, then a quadratic); tol and max_iter are not used.
  Vector inverse_flow(Workspace& ws, const VectorRef& f, double tol = 1e-15, int max_iter = 10000) const;

  // --- batch -----------------------------------------------------------------------------------------------
  /// Velocities of `batch` poses. poses: batch x pose_rows x pose_cols doubles, each pose row-major (numpy C
  /// order); out: batch x velocity_dim(), row-major. Runs on up to `threads` std::threads (0: one per hardware
  /// thread, fewer for small batches), one Workspace each. Throws DomainError naming the first bad pose.
  void evaluate(const double* poses, std::size_t batch, double* out, int threads = 0) const;
  void evaluate(const double* poses, std::size_t batch, double* out, const PoseRef& target, int threads = 0) const;

  /// Integrates `batch` starts (poses as for evaluate) by explicit steps of the group's motion
  /// (liesvf/field/rollout.hpp), each start on its own, on up to opt.threads std::threads. Throws ShapeError
  /// / DomainError for bad options or a bad start (naming the first); a velocity that turns non-finite on the
  /// way is not an error (the start is frozen and flagged). Allocates the result before integrating; the steps
  /// allocate nothing.
  RolloutResult rollout(const double* poses, std::size_t batch, const RolloutOptions& opt) const;
  RolloutResult rollout(const double* poses, std::size_t batch, const RolloutOptions& opt,
                        const PoseRef& target) const;

  /// Real-time core (used by the SE3 adapter): no throw, no allocation. Validates pose and target (shapes
  /// included) and writes the velocity into out; returns false if either is invalid or the result is not finite.
  bool try_velocity(Workspace& ws, const PoseRef& pose, const PoseRef& target, Vector& out) const noexcept;

 private:
  friend class ModulatedField;  // its rollout runs the same integrator on the field's model
  explicit VectorField(std::shared_ptr<const detail::FieldModel> model);
  void check_workspace(const Workspace& ws) const;
  std::shared_ptr<const detail::FieldModel> m_;
};

}  // namespace liesvf
