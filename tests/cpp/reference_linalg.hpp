#pragma once
// Independent references for the tests: Eigen's JacobiSVD (not the library's eigen-decompositions), compiled once
// in reference_linalg.cpp (liesvf_test_support): instantiated in every test file it cost ~12 s of compile each.
#include <Eigen/Core>

namespace liesvf_test {

/// The singular values of M, descending.
Eigen::VectorXd singular_values(const Eigen::MatrixXd& M);
/// sigma_max(M).
double spectral_norm(const Eigen::MatrixXd& M);

/// M = U diag(s) V^T with full U (rows x rows) and V (cols x cols); s descending.
struct FullSvd {
  Eigen::MatrixXd U, V;
  Eigen::VectorXd s;
};
FullSvd full_svd(const Eigen::MatrixXd& M);

/// The minimum-norm least-squares solution of M x = b (SVD).
Eigen::VectorXd min_norm_solve(const Eigen::MatrixXd& M, const Eigen::VectorXd& b);

}  // namespace liesvf_test
