// The tests' reference SVD (reference_linalg.hpp).
#include "reference_linalg.hpp"

#include <Eigen/SVD>

namespace liesvf_test {

Eigen::VectorXd singular_values(const Eigen::MatrixXd& M) {
  return Eigen::JacobiSVD<Eigen::MatrixXd>(M).singularValues();
}

double spectral_norm(const Eigen::MatrixXd& M) { return singular_values(M)(0); }

FullSvd full_svd(const Eigen::MatrixXd& M) {
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(M, Eigen::ComputeFullU | Eigen::ComputeFullV);
  return {svd.matrixU(), svd.matrixV(), svd.singularValues()};
}

Eigen::VectorXd min_norm_solve(const Eigen::MatrixXd& M, const Eigen::VectorXd& b) {
  return Eigen::JacobiSVD<Eigen::MatrixXd>(M, Eigen::ComputeThinU | Eigen::ComputeThinV).solve(b);
}

}  // namespace liesvf_test
