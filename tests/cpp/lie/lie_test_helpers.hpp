#pragma once
// Shared by the Lie-group gtests (test_lie.cpp, test_lie_{so2,so3,se2,se3}.cpp): error measures in long double, the
// worst-error log line, random unit vectors and log-uniform draws. Included by one translation unit per test
// executable (internal linkage).
#include <gtest/gtest.h>

#include <cmath>
#include <iomanip>
#include <iostream>
#include <limits>
#include <random>
#include <vector>
#include <string>

#include "liesvf/lie/lie.hpp"

using namespace liesvf;
using LD = long double;

namespace {

constexpr int kSamples = 10000;
constexpr double kPi = 3.14159265358979323846;

template <class A, class B>
double max_abs_diff(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b) {
  return static_cast<double>((a.template cast<LD>() - b.template cast<LD>()).cwiseAbs().maxCoeff());
}
/// Normwise relative error max|a - b| / max(max|b|, floor).
template <class A, class B>
double rel_err(const Eigen::MatrixBase<A>& a, const Eigen::MatrixBase<B>& b, double floor = 1e-300) {
  const double scale = std::max(static_cast<double>(b.template cast<LD>().cwiseAbs().maxCoeff()), floor);
  return max_abs_diff(a, b) / scale;
}
template <class M>
bool finite(const Eigen::MatrixBase<M>& m) {
  return lie::all_finite(m);
}

struct Worst {
  std::string label;
  double value = 0;
  explicit Worst(std::string l) : label(std::move(l)) {}
  void add(double e) {
    if (!(e <= value)) value = e;  // NaN sticks
  }
  ~Worst() { std::cout << "  [worst] " << std::left << std::setw(48) << label << " " << value << "\n"; }
};

double log_uniform(std::mt19937_64& g, double lo, double hi) {
  std::uniform_real_distribution<double> u(std::log(lo), std::log(hi));
  return std::exp(u(g));
}
Eigen::Vector3d random_unit3(std::mt19937_64& g) {
  std::normal_distribution<double> n(0, 1);
  Eigen::Vector3d v(n(g), n(g), n(g));
  return v / v.norm();
}

}  // namespace
