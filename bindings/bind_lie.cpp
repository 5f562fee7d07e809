// liesvf._core.lie: the Lie-group core (cpp/include/liesvf/lie, docs/conventions.md) on numpy arrays.
// Every function is batched over leading dimensions: `se3_exp(xi (*, 6)) -> (*, 4, 4)`, looping in C++ over a
// C-contiguous float64 copy of the input. Functions of two arrays need equal batch shapes (the Python layer,
// liesvf.lie, broadcasts first). Names are `<group>_<function>`, groups so2, so3, se2, se3, s2; the group
// functions come from one template over the group structs (bind_group<G>). The SO(2) tangent is a scalar
// (theta (*)); its Ad and Jacobians (all 1) come back as (*, 1, 1).
// Errors: wrong trailing shape -> ShapeError; NaN/inf, a non-orthonormal rotation (beyond
// lie::kDefaultTolerance), a bad homogeneous row or a non-unit S2 point -> DomainError (both ValueError).
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <cctype>
#include <cmath>
#include <string>
#include <type_traits>
#include <vector>

#include "bindings.hpp"
#include "liesvf/errors.hpp"
#include "liesvf/lie/lie.hpp"

namespace py = pybind11;

namespace liesvf_py {
namespace {

using Array = py::array_t<double, py::array::c_style | py::array::forcecast>;
using Shape = std::vector<py::ssize_t>;

// Trailing shape of one element: Tr<> a scalar, Tr<N> a vector, Tr<R, C> a matrix (row-major in numpy's C order).
template <int... D>
struct Tr;
template <>
struct Tr<> {
  static constexpr int kSize = 1;
  static Shape dims() { return {}; }
  static double in(const double* p) { return *p; }
  static void out(double* p, double v) { *p = v; }
};
template <int N>
struct Tr<N> {
  static constexpr int kSize = N;
  static Shape dims() { return {N}; }
  static Eigen::Map<const Eigen::Matrix<double, N, 1>> in(const double* p) {
    return Eigen::Map<const Eigen::Matrix<double, N, 1>>(p);
  }
  template <class M>
  static void out(double* p, const M& v) {
    Eigen::Map<Eigen::Matrix<double, N, 1>> o(p);
    o = v;
  }
};
template <int R, int C>
struct Tr<R, C> {
  static constexpr int kSize = R * C;
  using Mat = Eigen::Matrix<double, R, C, Eigen::RowMajor>;
  static Shape dims() { return {R, C}; }
  static Eigen::Map<const Mat> in(const double* p) { return Eigen::Map<const Mat>(p); }
  template <class M>
  static void out(double* p, const M& v) {
    Eigen::Map<Mat> o(p);
    o = v;
  }
};

std::string shape_str(const Array& a) {
  std::string s = "(";
  for (py::ssize_t i = 0; i < a.ndim(); ++i) s += (i ? ", " : "") + std::to_string(a.shape(i));
  return s + (a.ndim() == 1 ? ",)" : ")");
}
std::string dims_str(const Shape& d) {
  std::string s = "[...";
  for (auto k : d) s += ", " + std::to_string(k);
  return s + "]";
}

// The batch shape of `a` given its element shape, or ShapeError.
Shape batch_of(const Array& a, const Shape& elem, const char* fn, const char* arg) {
  const py::ssize_t nb = a.ndim() - static_cast<py::ssize_t>(elem.size());
  bool ok = nb >= 0;
  for (size_t k = 0; ok && k < elem.size(); ++k) ok = a.shape(nb + static_cast<py::ssize_t>(k)) == elem[k];
  if (!ok)
    throw liesvf::ShapeError(std::string(fn) + ": " + arg + " must have shape " + dims_str(elem) + ", got " +
                             shape_str(a));
  return Shape(a.shape(), a.shape() + nb);
}
py::ssize_t count_of(const Shape& batch) {
  py::ssize_t n = 1;
  for (auto k : batch) n *= k;
  return n;
}
Shape concat(Shape a, const Shape& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// Per-element input checks; `what` is "fn: arg[i]" (built only on failure).
struct Ctx {
  const char* fn;
  const char* arg;
  py::ssize_t i;
  std::string what() const { return std::string(fn) + ": " + arg + "[" + std::to_string(i) + "]"; }
};
struct Finite {
  template <class X>
  void operator()(const X& x, const Ctx& c) const {
    if constexpr (std::is_arithmetic_v<X>) {
      if (!std::isfinite(x)) throw liesvf::DomainError(c.what() + ": contains NaN or inf");
    } else if (!liesvf::lie::all_finite(x)) {
      throw liesvf::DomainError(c.what() + ": contains NaN or inf");
    }
  }
};
struct Rotation {
  template <class X>
  void operator()(const X& x, const Ctx& c) const {
    if (!(liesvf::lie::rotation_error(x) <= liesvf::lie::kDefaultTolerance))
      liesvf::lie::check_rotation(x, liesvf::lie::kDefaultTolerance, c.what().c_str());
  }
};
struct Rigid {
  template <class X>
  void operator()(const X& x, const Ctx& c) const {
    if (!(liesvf::lie::rigid_error(x) <= liesvf::lie::kDefaultTolerance))
      liesvf::lie::check_rigid(x, liesvf::lie::kDefaultTolerance, c.what().c_str());
  }
};
struct Unit {
  template <class X>
  void operator()(const X& x, const Ctx& c) const {
    if (!liesvf::s2::is_valid(x)) liesvf::s2::validate(x, liesvf::lie::kDefaultTolerance, c.what().c_str());
  }
};

template <class TIn, class TOut, class Chk, class F>
Array unary(const char* fn, const char* arg, const Array& a, Chk chk, F f) {
  const Shape batch = batch_of(a, TIn::dims(), fn, arg);
  const py::ssize_t n = count_of(batch);
  Array out(concat(batch, TOut::dims()));
  const double* src = a.data();
  double* dst = out.mutable_data();
  for (py::ssize_t i = 0; i < n; ++i) {
    const auto x = TIn::in(src + i * TIn::kSize);
    chk(x, Ctx{fn, arg, i});
    TOut::out(dst + i * TOut::kSize, f(x));
  }
  return out;
}

template <class TA, class TB, class TOut, class ChkA, class ChkB, class F>
Array binary(const char* fn, const char* an, const char* bn, const Array& a, const Array& b, ChkA ca, ChkB cb, F f) {
  const Shape batch = batch_of(a, TA::dims(), fn, an);
  const Shape batch_b = batch_of(b, TB::dims(), fn, bn);
  if (batch != batch_b)
    throw liesvf::ShapeError(std::string(fn) + ": batch shapes of " + an + " " + shape_str(a) + " and " + bn + " " +
                             shape_str(b) + " differ");
  const py::ssize_t n = count_of(batch);
  Array out(concat(batch, TOut::dims()));
  const double* pa = a.data();
  const double* pb = b.data();
  double* dst = out.mutable_data();
  for (py::ssize_t i = 0; i < n; ++i) {
    const auto x = TA::in(pa + i * TA::kSize);
    const auto y = TB::in(pb + i * TB::kSize);
    ca(x, Ctx{fn, an, i});
    cb(y, Ctx{fn, bn, i});
    TOut::out(dst + i * TOut::kSize, f(x, y));
  }
  return out;
}

// is_valid over a batch: bool[...] (shape errors still raise).
template <class TIn, class F>
py::array_t<bool> validity(const char* fn, const Array& a, double tol, F f) {
  const Shape batch = batch_of(a, TIn::dims(), fn, "x");
  const py::ssize_t n = count_of(batch);
  py::array_t<bool> out(batch);
  bool* dst = out.mutable_data();
  for (py::ssize_t i = 0; i < n; ++i) dst[i] = f(TIn::in(a.data() + i * TIn::kSize), tol);
  return out;
}

template <class I, class O>
struct InOut {
  using In = I;
  using Out = O;
};

// The tangent's numpy shape: a scalar for SO(2) (theta[...]), else [..., d]; G's maps take an Eigen d-vector.
template <class G>
struct TangentTr : Tr<G::kDof> {};
template <>
struct TangentTr<liesvf::lie::SO2> {
  static constexpr int kSize = 1;
  static Shape dims() { return {}; }
  static Eigen::Map<const Eigen::Matrix<double, 1, 1>> in(const double* p) {
    return Eigen::Map<const Eigen::Matrix<double, 1, 1>>(p);
  }
  template <class M>
  static void out(double* p, const M& v) {
    *p = v(0, 0);
  }
};

std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}
// Docstring shapes in zuko's notation: "(*, 3)", "(*)" (error messages keep numpy's "[..., 3]").
std::string shape_doc(const Shape& d) {
  std::string s = "(*";
  for (auto k : d) s += ", " + std::to_string(k);
  return s + ")";
}
std::string dims_doc(const char* name, const Shape& d) { return std::string(name) + " " + shape_doc(d); }

// One group's functions, named <group>_<map> (so3_exp, ...), from the group struct G (liesvf/lie/group_base.hpp):
// element shapes, argument names and the pose check (rotation or rigid transform) all come from G.
template <class G>
void bind_group(py::module_& m, py::dict& table) {
  py::dict facts;
  facts["tangent_name"] = G::kTangentName;
  facts["tangent_layout"] = G::kTangentLayout;
  facts["pose_name"] = G::kPoseName;
  facts["dof"] = G::kDof;
  facts["pose_rows"] = G::kPoseRows;
  facts["rot_dim"] = G::kRotDim;
  facts["rot_begin"] = G::kRotBegin;
  facts["rot_dof"] = G::kRotDof;
  facts["pos_dof"] = G::kPosDof;
  facts["rigid"] = G::kRigid;
  table[G::kName] = facts;

  using T = TangentTr<G>;
  using P = Tr<G::kPoseRows, G::kPoseRows>;
  using J = Tr<G::kDof, G::kDof>;
  using X = Tr<G::kRotDim>;
  using PoseCheck = std::conditional_t<G::kRigid, Rigid, Rotation>;
  const std::string prefix = lower(G::kName) + "_";
  const char* tn = G::kTangentName;
  const char* pn = G::kPoseName;
  const std::string t_doc = dims_doc(tn, T::dims()) + (std::string(G::kTangentLayout) != tn
                                                           ? std::string(" = ") + G::kTangentLayout
                                                           : std::string());
  const std::string p_doc = dims_doc(pn, P::dims()), j_doc = dims_doc("", J::dims());

  // f: x -> G::map(x) for one element; In/Out the element shapes, Chk the input check.
  auto unary_map = [&](const char* map, const char* arg, auto in_out, auto chk, auto f, const std::string& doc) {
    using InOut = decltype(in_out);
    const std::string fn = prefix + map;
    m.def(
        fn.c_str(),
        [fn, arg, chk, f](const Array& a) {
          return unary<typename InOut::In, typename InOut::Out>(fn.c_str(), arg, a, chk, f);
        },
        py::arg(arg), doc.c_str());
  };
  const auto tangent_map = [&](const char* map, auto out, auto f, const std::string& doc) {
    unary_map(map, tn, InOut<T, decltype(out)>{}, Finite{}, f, doc);
  };
  unary_map("exp", tn, InOut<T, P>{}, Finite{}, [](const auto& x) { return G::exp(x); }, t_doc + " -> " + p_doc);
  unary_map("log", pn, InOut<P, T>{}, PoseCheck{}, [](const auto& x) { return G::log(x); }, p_doc + " -> " + t_doc);
  unary_map("hat", tn, InOut<T, P>{}, Finite{}, [](const auto& x) { return G::hat(x); }, t_doc + " -> " + shape_doc(P::dims()));
  unary_map("vee", "M", InOut<P, T>{}, Finite{}, [](const auto& x) { return G::vee(x); },
            "M " + shape_doc(P::dims()) + " -> " + t_doc + " (antisymmetric part of the rotation block)");
  unary_map("adjoint", pn, InOut<P, J>{}, PoseCheck{}, [](const auto& x) { return G::adjoint(x); },
            p_doc + " -> Ad" + j_doc);
  tangent_map("left_jacobian", J{}, [](const auto& x) { return G::left_jacobian(x); }, t_doc + " -> J_l" + j_doc);
  tangent_map("right_jacobian", J{}, [](const auto& x) { return G::right_jacobian(x); }, t_doc + " -> J_r" + j_doc);
  tangent_map("left_jacobian_inv", J{}, [](const auto& x) { return G::left_jacobian_inv(x); },
              t_doc + " -> J_l^-1" + j_doc);
  tangent_map("right_jacobian_inv", J{}, [](const auto& x) { return G::right_jacobian_inv(x); },
              t_doc + " -> J_r^-1" + j_doc);
  unary_map("inverse", pn, InOut<P, P>{}, PoseCheck{}, [](const auto& x) { return G::inverse(x); },
            p_doc + " -> its inverse");

  const std::string compose = prefix + "compose", act = prefix + "act", valid = prefix + "is_valid";
  m.def(
      compose.c_str(),
      [compose](const Array& a, const Array& b) {
        return binary<P, P, P>(compose.c_str(), "A", "B", a, b, PoseCheck{}, PoseCheck{},
                               [](const auto& x, const auto& y) { return G::compose(x, y); });
      },
      py::arg("A"), py::arg("B"), ("A, B " + shape_doc(P::dims()) + " -> A B").c_str());
  m.def(
      act.c_str(),
      [act, pn](const Array& a, const Array& b) {
        return binary<P, X, X>(act.c_str(), pn, "p", a, b, PoseCheck{}, Finite{},
                               [](const auto& x, const auto& y) { return G::act(x, y); });
      },
      py::arg(pn), py::arg("p"), (p_doc + ", p " + shape_doc(X::dims()) + " -> the moved point").c_str());
  m.def(
      valid.c_str(),
      [valid](const Array& a, double tol) {
        return validity<P>(valid.c_str(), a, tol, [](const auto& x, double t) { return G::is_valid(x, t); });
      },
      py::arg(pn), py::arg("tol") = liesvf::lie::kDefaultTolerance);
}

void bind_s2(py::module_& m) {
  namespace g = liesvf::s2;
  using V = Tr<2>;
  using X = Tr<3>;
  const auto un = [&](const char* fn, const char* arg, auto in_out, auto chk, auto f, const char* doc) {
    using IO = decltype(in_out);
    m.def(fn, [fn, arg, chk, f](const Array& a) { return unary<typename IO::In, typename IO::Out>(fn, arg, a, chk, f); },
          py::arg(arg), doc);
  };
  const auto bin = [&](const char* fn, const char* an, const char* bn, auto in_out, auto ca, auto f, const char* doc) {
    using IO = decltype(in_out);
    m.def(
        fn,
        [fn, an, bn, ca, f](const Array& a, const Array& b) {
          return binary<typename IO::In, X, typename IO::Out>(fn, an, bn, a, b, ca, Unit{}, f);
        },
        py::arg(an), py::arg(bn), doc);
  };
  // (v, base) / (x, base): the argument order of liesvf.lie.S2, liesvf.lie.torch and s2::exp(v, base).
  bin("s2_exp_at", "v", "base", InOut<V, X>{}, Finite{}, [](const auto& v, const auto& b) { return g::exp(v, b); },
      "v (*, 2), base (*, 3) -> x (*, 3) = R_b [sin|v| v/|v|; cos|v|]");
  bin("s2_log_at", "x", "base", InOut<X, V>{}, Unit{}, [](const auto& x, const auto& b) { return g::log(x, b); },
      "x (*, 3), base (*, 3) -> v (*, 2), |v| in [0, pi]");
  un("s2_tangent_basis", "base", InOut<X, Tr<3, 2>>{}, Unit{}, [](const auto& b) { return g::tangent_basis(b); },
     "base (*, 3) -> [e1, e2] (*, 3, 2) (first two columns of R_b)");
  un("s2_base_rotation", "base", InOut<X, Tr<3, 3>>{}, Unit{}, [](const auto& b) { return g::base_rotation(b); },
     "base (*, 3) -> R_b (*, 3, 3)");
  un("s2_exp", "v", InOut<V, X>{}, Finite{}, [](const auto& v) { return g::exp(v); },
     "v (*, 2) -> [sin|v| v/|v|; cos|v|] (at e_z)");
  un("s2_log", "x", InOut<X, V>{}, Unit{}, [](const auto& x) { return g::log(x); }, "x (*, 3) -> v (*, 2) (at e_z)");
  un("s2_exp_derivative", "v", InOut<V, Tr<3, 2>>{}, Finite{}, [](const auto& v) { return g::exp_derivative(v); },
     "v (*, 2) -> d[sin|v| v/|v|; cos|v|]/dv (*, 3, 2)");
  m.def("s2_is_valid", [](const Array& a, double tol) {
    return validity<X>("s2_is_valid", a, tol, [](const auto& x, double t) { return g::is_valid(x, t); });
  }, py::arg("x"), py::arg("tol") = liesvf::lie::kDefaultTolerance);
}

}  // namespace

void bind_lie(py::module_& m) {
  py::module_ lie = m.def_submodule(
      "lie",
      "Lie groups SO(2), SO(3), SE(2), SE(3) and the sphere S2 on numpy arrays, batched over leading dimensions "
      "(docs/conventions.md). Wrong shapes raise ShapeError, NaN/inf, non-orthonormal rotations and non-unit S2 "
      "points raise DomainError (both ValueError).");
  lie.attr("DEFAULT_TOLERANCE") = liesvf::lie::kDefaultTolerance;
  py::dict groups;
  bind_group<liesvf::lie::SO2>(lie, groups);
  bind_group<liesvf::lie::SO3>(lie, groups);
  bind_group<liesvf::lie::SE2>(lie, groups);
  bind_group<liesvf::lie::SE3>(lie, groups);
  // {name: facts} of the matrix groups, from their C++ structs (liesvf/lie/group_base.hpp): liesvf.lie builds
  // its classes from it.
  lie.attr("GROUPS") = groups;
  bind_s2(lie);
}

}  // namespace liesvf_py
