// The extension module dinemo._dinemo: the exception type and the bindings of each unit.
#include "common.hpp"

#include <cmath>

#include "dinemo/core/error.hpp"

namespace dinemo::python {

py::array PoseMatrix(const Rigid3d& T) {
  py::array_t<double> out({4, 4});
  const Eigen::Matrix4d M = T.Matrix();
  auto v = out.mutable_unchecked<2>();
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 4; ++c) v(r, c) = M(r, c);
  return out;
}

Rigid3d PoseFromMatrix(const py::handle& obj, const std::string& what) {
  const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(obj);
  if (!a || a.ndim() != 2 || a.shape(0) != 4 || a.shape(1) != 4)
    throw py::value_error(what + ": expected a 4x4 matrix [R t; 0 1]");
  const auto v = a.unchecked<2>();
  Eigen::Matrix3d R;
  Eigen::Vector3d t;
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) R(r, c) = v(r, c);
    t(r) = v(r, 3);
  }
  if (!R.allFinite() || !t.allFinite()) throw py::value_error(what + ": the matrix is not finite");
  if ((R.transpose() * R - Eigen::Matrix3d::Identity()).cwiseAbs().maxCoeff() > 1e-6 || R.determinant() < 0)
    throw py::value_error(what + ": the upper-left 3x3 block is not a rotation");
  return Rigid3d(R, t);
}

}  // namespace dinemo::python

PYBIND11_MODULE(_dinemo, m) {
  namespace py = pybind11;
  m.doc() = "dinemo: category-level pose estimation with neural mesh models (C++ core)";
  // dinemo::Error keeps its message; RuntimeError is its base, as std::runtime_error is in C++.
  py::register_exception<dinemo::Error>(m, "Error", PyExc_RuntimeError);
  dinemo::python::BindGeometry(m);
  dinemo::python::BindRaster(m);
  dinemo::python::BindEstimate(m);
  dinemo::python::BindFeatures(m);
  dinemo::python::BindData(m);
  dinemo::python::BindTrain(m);
  dinemo::python::BindLikelihood(m);
#if DINEMO_PYTHON_WITH_BACKBONE
  dinemo::python::BindBackbone(m);
#endif
}
