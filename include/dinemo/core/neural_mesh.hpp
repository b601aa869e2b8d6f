#pragma once
/// \file
/// Neural mesh: a template mesh with one learned unit feature per vertex and a background bank.

#include <Eigen/Core>
#include <cmath>
#include <string>
#include <string_view>

#include "dinemo/core/error.hpp"
#include "dinemo/core/scalar.hpp"
#include "dinemo/core/neural_mesh_fwd.hpp"
#include "dinemo/core/triangle_mesh.hpp"

namespace dinemo {

/// Row-major feature matrix type with `Dim` columns (a compile-time dimension or Eigen::Dynamic).
/// A single column cannot be row-major in Eigen; it is stored column-major (same memory layout).
template <typename Scalar, int Dim>
using FeatureMatrix =
    Eigen::Matrix<Scalar, Eigen::Dynamic, Dim, (Dim == 1 ? Eigen::ColMajor : Eigen::RowMajor)>;

/// N = {V, F; C; B}: the category template, its vertex features and the background bank.
///
/// Shapes: `vertex_features` N×D (row i belongs to mesh vertex i), `background_features` K×D.
/// All rows are unit vectors once Normalize() has run; Check() enforces it.
template <typename Scalar, int Dim>  // Dim defaults to Eigen::Dynamic (core/neural_mesh_fwd.hpp)
struct NeuralMesh {
  using Features = FeatureMatrix<Scalar, Dim>;
  static constexpr int kDim = Dim;

  TriangleMesh<Scalar> mesh;
  Features vertex_features;      ///< N×D, unit rows
  Features background_features;  ///< K×D, unit rows (K may be 0)
  std::string category;          ///< e.g. "car"
  /// Identity of the backbone whose features these are (e.g. "classical:v1:stride=8:dim=128"),
  /// recorded at training; empty when unknown. Estimation with another backbone is refused.
  std::string backbone;

  [[nodiscard]] Eigen::Index FeatureDim() const { return vertex_features.cols(); }
  [[nodiscard]] Eigen::Index NumVertices() const { return mesh.NumVertices(); }
  [[nodiscard]] Eigen::Index NumBackground() const { return background_features.rows(); }

  /// Scales every feature row to unit length. Throws for an all-zero or non-finite row, which has
  /// no direction; the message starts with `source` (with `background_source` for the background
  /// rows, when given: e.g. the files the banks came from).
  void Normalize(std::string_view source = "NeuralMesh::Normalize", std::string_view background_source = {}) {
    NormalizeRows(vertex_features, source, "vertex_features");
    NormalizeRows(background_features, background_source.empty() ? source : background_source, "background_features");
  }

  /// Validates shapes, finiteness and unit norms (to `tolerance`), and the mesh itself. Errors
  /// start with `source`, those of background rows with `background_source` when given.
  void Check(std::string_view source = "neural mesh", double tolerance = 1e-4,
             std::string_view background_source = {}) const {
    mesh.Check(source);
    DINEMO_CHECK(vertex_features.rows() == mesh.NumVertices(), source, ": vertex_features has ",
                 vertex_features.rows(), " rows but the mesh has ", mesh.NumVertices(), " vertices");
    DINEMO_CHECK(vertex_features.cols() > 0, source, ": vertex_features has no columns");
    DINEMO_CHECK(background_features.rows() == 0 ||
                     background_features.cols() == vertex_features.cols(),
                 source, ": background_features has dimension ", background_features.cols(),
                 " but vertex_features has ", vertex_features.cols());
    CheckRows(vertex_features, source, "vertex_features", tolerance);
    CheckRows(background_features, background_source.empty() ? source : background_source, "background_features",
              tolerance);
  }

 private:
  static void NormalizeRows(Features& m, std::string_view source, std::string_view name) {
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
      const Scalar n = m.row(i).norm();
      DINEMO_CHECK(std::isfinite(ToDouble(n)), source, ": ", name, " row ", i, " is not finite");
      DINEMO_CHECK(n > Scalar(0), source, ": ", name, " row ", i, " is zero");
      m.row(i) /= n;
    }
  }
  static void CheckRows(const Features& m, std::string_view source, std::string_view name,
                        double tolerance) {
    for (Eigen::Index i = 0; i < m.rows(); ++i) {
      const double n = ToDouble(Scalar(m.row(i).norm()));
      DINEMO_CHECK(std::isfinite(n), source, ": ", name, " row ", i, " is not finite");
      DINEMO_CHECK(std::abs(n - 1.0) <= tolerance, source, ": ", name, " row ", i,
                   " has norm ", n, ", expected a unit vector (NeuralMesh::Normalize; on the CLI, "
                   "neural-mesh --normalize)");
    }
  }
};

}  // namespace dinemo
