// The latent dynamics y_dot = -s(y) sigma(y) K (y - y*) (the speed factor s, the speed limit sigma, the rates K)
// pulled back through the flow and the chart: the chart velocity, the public velocity and the latent of a pose
// (cpp/include/liesvf/field/vector_field.hpp). Allocation-free, exception-free.
#include <Eigen/LU>
#include <cmath>

#include "chart.hpp"
#include "field_kernels.hpp"

namespace liesvf::detail {

// s(w) = exp(mid + half tanh(n(w))) in speed_range, by the operations of liesvf.speed_factor.SpeedFactor;
// w = F(u) - F(0). 1 without a speed factor.
double FieldKernels::speed_factor(const FieldModel& m, Workspace& ws, const Vector& w) noexcept {
  if (m.speed_W.empty()) return 1.0;
  const std::size_t last = m.speed_W.size() - 1;
  for (std::size_t k = 0; k < last; ++k) {
    Eigen::VectorXd& a = ws.speed_act_[k];
    if (k == 0)
      a.noalias() = m.speed_W[0] * w;
    else
      a.noalias() = m.speed_W[k] * ws.speed_act_[k - 1];
    a = (a + m.speed_b[k]).array().tanh().matrix();
  }
  const double n = (last == 0 ? m.speed_W[0].row(0).dot(w) : m.speed_W[last].row(0).dot(ws.speed_act_[last - 1])) +
                   m.speed_b[last](0);
  return std::exp(m.speed_log_mid + m.speed_log_half * std::tanh(n));
}

// z_dot = -D J_F(u)^-1 sigma K (F(u) - F(0)), u = D^-1 z (J_F is invertible: its singular values are
// >= conditioning.sigma_min > 0).
void FieldKernels::chart_velocity(const FieldModel& m, Workspace& ws, const Vector& z, Vector& zd) noexcept {
  const Vector u = z.cwiseQuotient(m.D);
  Vector f;
  Matrix J;
  flow(m, ws, u, f, &J);
  // y_dot = -s(y) sigma(y) K (y - y*) in latent units is -s sigma K (F(u) - F(0)) in normalised ones (K, D
  // diagonal)
  const Vector w = f - m.f0;
  Vector kf = m.kappa.cwiseProduct(w);
  if (std::isfinite(m.latent_speed)) {
    const double ky2 = kf.cwiseProduct(m.D).squaredNorm() / (m.latent_speed * m.latent_speed);
    kf *= 1.0 / std::sqrt(1.0 + ky2);
  }
  kf *= speed_factor(m, ws, w);  // 1 without a speed factor
  // At the equilibrium the velocity is exactly 0 whatever J_F (a valid spline file's slopes may underflow it).
  if ((kf.array() == 0.0).all()) {
    zd.setZero(m.d);
    return;
  }
  const Eigen::PartialPivLU<Matrix> lu(J);
  const Vector jw = lu.solve(kf);
  zd = -m.D.cwiseProduct(jw);
}

void FieldKernels::velocity(const FieldModel& m, Workspace& ws, const PoseRef& x, const Frame& fr, Vector& v) noexcept {
  Vector z, zd;
  chart_impl(m, x, fr, z);
  chart_velocity(m, ws, z, zd);
  differential_impl(m, fr, z, zd, v);
}

void FieldKernels::latent(const FieldModel& m, Workspace& ws, const PoseRef& x, const Frame& fr, Vector& y) noexcept {
  Vector z, f;
  chart_impl(m, x, fr, z);
  flow(m, ws, z.cwiseQuotient(m.D), f, nullptr);
  y = m.D.cwiseProduct(f - m.f0);
}

}  // namespace liesvf::detail
