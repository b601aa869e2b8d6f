#pragma once
// Shared by the binding units: the bound C++ types, the array checks every entry point applies,
// and read-only zero-copy views of C++-owned buffers.
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <array>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/core/neural_mesh.hpp"
#include "dinemo/core/pose.hpp"
#include "dinemo/core/triangle_mesh.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/features/any_extractor.hpp"

namespace dinemo::python {
namespace py = pybind11;

using Mesh = TriangleMesh<double>;
using NMesh = NeuralMesh<float>;

void BindGeometry(py::module_& m);
void BindRaster(py::module_& m);
void BindEstimate(py::module_& m);
void BindFeatures(py::module_& m);
void BindData(py::module_& m);
void BindTrain(py::module_& m);
void BindLikelihood(py::module_& m);
/// dinemo::backbone's extractors (built when the module links it: DINEMO_PYTHON_WITH_BACKBONE).
void BindBackbone(py::module_& m);

/// The Python `Extractor`: a FeatureExtractor behind AnyExtractor (with its identity), either a
/// Python callable (CallbackExtractor, features.cpp) or a native one. `serial`: a native
/// extractor whose Extract keeps working memory takes `busy` for each call (a callable needs no
/// lock: the GIL serialises it).
struct PyExtractor {
  std::shared_ptr<AnyExtractor> any;
  bool serial = false;
  std::mutex busy;

  /// Extract without the GIL held by the caller (the callable takes it back itself).
  FeatureMap<float> Extract(const ImageViewU8& image) {
    if (!serial) return any->Extract(image);
    const std::lock_guard lock(busy);
    return any->Extract(image);
  }
};

/// A FeatureExtractor over a PyExtractor, for the library's templates (BuildTemplateFeatures,
/// the record input): Extract goes through PyExtractor::Extract.
struct ExtractorRef {
  PyExtractor* e;
  FeatureMap<float> Extract(const ImageViewU8& image) { return e->Extract(image); }
  [[nodiscard]] int Stride() const { return e->any->Stride(); }
  [[nodiscard]] int Dim() const { return e->any->Dim(); }
};

/// FeatureMap::Check (every value finite, dinemo.Error naming the first one that is not) with a
/// vectorised pass first: the per-value check runs only to name a value that fails.
void CheckFinite(const FeatureMap<float>& map, const std::string& what);
/// Copies n floats from `src` to `dst` and tells whether all were finite, in one pass over the
/// memory (the exponent bits of every value compared with all ones).
bool CopyAllFinite(const float* src, float* dst, std::size_t n);
/// An (H, W, D) float32 array that owns `map`'s values (moved, no copy).
py::array FeatureMapArray(FeatureMap<float>&& map);
/// A float32 (H, W, D) C-contiguous array copied into a FeatureMap of `stride` (0: unknown).
FeatureMap<float> FeatureMapFromArray(const py::handle& obj, const std::string& what, int stride);
/// A 0/1 byte per pixel from an (H, W) uint8 array (nonzero = object).
std::vector<std::uint8_t> MaskFromArray(const py::handle& obj, const std::string& what, int height, int width);
/// An (H, W, 3) uint8 C-contiguous array as an image view (no copy; the array must outlive it).
ImageViewU8 ImageFromArray(const py::array_t<std::uint8_t>& arr);
py::array_t<std::uint8_t> CheckedImage(const py::handle& obj, const std::string& what);

/// The array `obj` as an array of T, without a copy, when it is a numpy array of exactly dtype T,
/// C-contiguous, with shape `shape` (−1: any extent). Otherwise raises TypeError (not an array,
/// wrong dtype) or ValueError (shape, layout), naming `what`.
template <typename T>
py::array_t<T> CheckedArray(const py::handle& obj, const std::string& what, std::initializer_list<py::ssize_t> shape) {
  if (!py::isinstance<py::array>(obj))
    throw py::type_error(what + ": expected a numpy.ndarray, got " + std::string(py::str(py::type::handle_of(obj).attr("__name__"))));
  const auto arr = py::reinterpret_borrow<py::array>(obj);
  const auto want = py::dtype::of<T>();
  if (!arr.dtype().is(want) && !(arr.dtype().kind() == want.kind() && arr.dtype().itemsize() == want.itemsize() &&
                                 arr.dtype().attr("isnative").template cast<bool>()))
    throw py::type_error(what + ": expected dtype " + want.attr("name").template cast<std::string>() + ", got " +
                         arr.dtype().attr("name").template cast<std::string>());
  auto shape_str = [&] {
    std::string s = "(";
    std::size_t i = 0;
    for (auto d : shape) s += (i++ ? ", " : "") + (d < 0 ? std::string("any") : std::to_string(d));
    return s + (shape.size() == 1 ? ",)" : ")");
  };
  if (arr.ndim() != static_cast<py::ssize_t>(shape.size()))
    throw py::value_error(what + ": expected " + std::to_string(shape.size()) + " dimensions " + shape_str() +
                          ", got " + std::to_string(arr.ndim()));
  py::ssize_t k = 0;
  for (auto d : shape) {
    if (d >= 0 && arr.shape(k) != d)
      throw py::value_error(what + ": expected shape " + shape_str() + ", got " +
                            std::string(py::str(arr.attr("shape"))));
    ++k;
  }
  if (!(arr.flags() & py::array::c_style))
    throw py::value_error(what + ": the array must be C-contiguous (numpy.ascontiguousarray copies it)");
  return py::reinterpret_borrow<py::array_t<T>>(arr);
}

/// A read-only numpy view of `count` rows of `shape` at `data`, owned by `owner` (kept alive by
/// the view). Read-only so that the C++ invariants checked at construction (face indices in
/// range, unit feature rows) cannot be broken behind the object's back.
template <typename T>
py::array ReadOnlyView(const T* data, std::initializer_list<py::ssize_t> shape, const py::handle& owner) {
  std::vector<py::ssize_t> dims(shape);
  py::array a;
  py::ssize_t n = 1;
  for (auto d : dims) n *= d;
  if (n == 0) a = py::array_t<T>(dims);  // empty: a fresh array (an empty Eigen matrix has no data)
  else a = py::array_t<T>(dims, data, owner);
  a.attr("setflags")(py::arg("write") = false);
  return a;
}

/// The 4×4 matrix [R t; 0 1] of a pose, as a fresh float64 array.
py::array PoseMatrix(const Rigid3d& T);
/// A pose from a 4×4 array-like [R t; 0 1]; ValueError when R is not a rotation (to 1e-6).
Rigid3d PoseFromMatrix(const py::handle& obj, const std::string& what);

}  // namespace dinemo::python
