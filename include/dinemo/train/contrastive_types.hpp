#pragma once
/// \file
/// The data of part-contrastive training: learnable parameters, their gradients, one image sample.

#include <Eigen/Core>
#include <cmath>
#include <cstdint>
#include <random>
#include <span>
#include <string_view>

#include "dinemo/core/error.hpp"
#include "dinemo/core/neural_mesh_fwd.hpp"
#include "dinemo/core/scalar.hpp"
#include "dinemo/core/feature_map.hpp"

namespace dinemo::train {

template <typename Scalar>
using RowMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;
template <typename Scalar>
using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;

/// Everything part-contrastive training learns. Bank rows are stored raw and unit-normalised
/// inside the loss (so Adam may move them off the sphere without changing the model).
template <typename Scalar>
struct ContrastiveParameters {
  RowMatrix<Scalar> vertex_bank;      ///< N×D, one row per mesh vertex
  RowMatrix<Scalar> background_bank;  ///< K×D clutter features (K may be 0)
  /// Optional linear projection head on frozen backbone features, z = W x + b:
  /// D×D_in weight and D bias; both empty for no head (then D_in = D).
  RowMatrix<Scalar> head_weight;
  Vector<Scalar> head_bias;

  [[nodiscard]] bool HasHead() const { return head_weight.size() > 0; }
  [[nodiscard]] Eigen::Index NumVertices() const { return vertex_bank.rows(); }
  [[nodiscard]] Eigen::Index NumBackground() const { return background_bank.rows(); }
  [[nodiscard]] Eigen::Index FeatureDim() const { return vertex_bank.cols(); }
  /// Dimension the backbone features must have.
  [[nodiscard]] Eigen::Index InputDim() const {
    return HasHead() ? head_weight.cols() : vertex_bank.cols();
  }

  void Check(std::string_view source = "ContrastiveParameters") const {
    DINEMO_CHECK(vertex_bank.rows() > 0 && vertex_bank.cols() > 0, source,
                 ": vertex_bank is empty");
    DINEMO_CHECK(background_bank.rows() == 0 || background_bank.cols() == vertex_bank.cols(),
                 source, ": background_bank has dimension ", background_bank.cols(),
                 " but vertex_bank has ", vertex_bank.cols());
    if (HasHead()) {
      DINEMO_CHECK(head_weight.rows() == vertex_bank.cols(), source, ": head_weight has ",
                   head_weight.rows(), " rows, expected D = ", vertex_bank.cols());
      DINEMO_CHECK(head_bias.size() == head_weight.rows(), source, ": head_bias has ",
                   head_bias.size(), " values, expected ", head_weight.rows());
    } else {
      DINEMO_CHECK(head_bias.size() == 0, source, ": head_bias set without head_weight");
    }
    const auto finite = [](const auto& m) {
      for (Eigen::Index i = 0; i < m.size(); ++i)
        if (!std::isfinite(ToDouble(m.data()[i]))) return false;
      return true;
    };
    DINEMO_CHECK(finite(vertex_bank), source, ": vertex_bank is not finite");
    DINEMO_CHECK(finite(background_bank), source, ": background_bank is not finite");
    DINEMO_CHECK(finite(head_weight) && finite(head_bias), source, ": head is not finite");
  }

  /// Random unit banks and (when d_in > 0) a random head with W ~ N(0, 1/d_in), b = 0.
  [[nodiscard]] static ContrastiveParameters Random(Eigen::Index num_vertices,
                                                    Eigen::Index num_background, Eigen::Index dim,
                                                    Eigen::Index d_in = 0, unsigned seed = 1) {
    std::mt19937 rng(seed);
    std::normal_distribution<double> n01(0.0, 1.0);
    const auto fill = [&](RowMatrix<Scalar>& m, Eigen::Index r, Eigen::Index c, double sd) {
      m.resize(r, c);
      for (Eigen::Index i = 0; i < m.size(); ++i) m.data()[i] = Scalar(sd * n01(rng));
    };
    ContrastiveParameters p;
    fill(p.vertex_bank, num_vertices, dim, 1.0);
    fill(p.background_bank, num_background, dim, 1.0);
    p.vertex_bank.rowwise().normalize();
    if (num_background > 0) p.background_bank.rowwise().normalize();
    if (d_in > 0) {
      fill(p.head_weight, dim, d_in, 1.0 / std::sqrt(static_cast<double>(d_in)));
      p.head_bias = Vector<Scalar>::Zero(dim);
    }
    return p;
  }
};

/// d loss / d parameters, same shapes as ContrastiveParameters (empty where not computed).
template <typename Scalar>
struct ContrastiveGradients {
  RowMatrix<Scalar> vertex_bank;
  RowMatrix<Scalar> background_bank;
  RowMatrix<Scalar> head_weight;
  Vector<Scalar> head_bias;

  /// Zeros shaped like `p` (bank entries only when `with_bank`).
  void SetZeroLike(const ContrastiveParameters<Scalar>& p, bool with_bank = true) {
    if (with_bank) {
      vertex_bank.setZero(p.vertex_bank.rows(), p.vertex_bank.cols());
      background_bank.setZero(p.background_bank.rows(), p.FeatureDim());
    } else {
      vertex_bank.resize(0, 0);
      background_bank.resize(0, 0);
    }
    head_weight.setZero(p.head_weight.rows(), p.head_weight.cols());
    head_bias.setZero(p.head_bias.size());
  }
};

/// One training image: frozen backbone features and the 2-D positions of the mesh vertices
/// (pseudo-labels, or projections under a known pose). All spans are borrowed.
template <typename Scalar>
struct ContrastiveSample {
  FeatureMapView<const Scalar> features;  ///< h×w×D_in backbone features
  int stride = 8;                         ///< image pixels per feature pixel
  /// 2N values, (x, y) of vertex j at [2j, 2j+1], in image pixels (dinemo convention: pixel
  /// (r, c) covers [c, c+1) × [r, r+1)). Vertex j samples feature pixel (⌊y/s⌋, ⌊x/s⌋).
  /// Non-finite positions are allowed for non-visible vertices; they exclude nothing.
  std::span<const float> positions;
  /// N flags: 1 = vertex j is a positive in this image (cross-entropy term). A visible vertex
  /// whose feature pixel falls outside the map is dropped and counted in LossTerms.
  std::span<const std::uint8_t> visible;
  /// Feature-pixel indices r·w + c of this image's background samples (clutter-similarity term).
  std::span<const std::int32_t> background_pixels;

  void Check(Eigen::Index num_vertices, Eigen::Index d_in,
             std::string_view source = "ContrastiveSample") const {
    DINEMO_CHECK(features.data != nullptr && features.height > 0 && features.width > 0, source,
                 ": empty feature map");
    DINEMO_CHECK(features.dim == d_in, source, ": features have D = ", features.dim,
                 ", the parameters expect ", d_in);
    DINEMO_CHECK(stride > 0, source, ": stride must be positive, got ", stride);
    DINEMO_CHECK(positions.size() == static_cast<std::size_t>(2 * num_vertices), source,
                 ": positions has ", positions.size(), " values, expected 2N = ", 2 * num_vertices);
    DINEMO_CHECK(visible.size() == static_cast<std::size_t>(num_vertices), source, ": visible has ",
                 visible.size(), " flags, expected N = ", num_vertices);
    for (std::size_t j = 0; j < visible.size(); ++j) {
      DINEMO_CHECK(!visible[j] || (std::isfinite(positions[2 * j]) && std::isfinite(positions[2 * j + 1])),
                   source, ": visible vertex ", j, " has a non-finite position");
    }
    const auto np = static_cast<std::int64_t>(features.height) * features.width;
    for (std::int32_t q : background_pixels) {
      DINEMO_CHECK(q >= 0 && q < np, source, ": background pixel ", q, " is outside the ",
                   features.height, "x", features.width, " map");
    }
  }

  /// Feature-pixel index of vertex j, or −1 when its position lies outside the map.
  [[nodiscard]] std::int64_t PixelOf(std::size_t j) const {
    const double x = positions[2 * j], y = positions[2 * j + 1];
    if (!std::isfinite(x) || !std::isfinite(y)) return -1;
    const double c = std::floor(x / stride), r = std::floor(y / stride);
    if (c < 0 || r < 0 || c >= features.width || r >= features.height) return -1;
    return static_cast<std::int64_t>(r) * features.width + static_cast<std::int64_t>(c);
  }
};

/// The parts of the loss, for logs and loss curves.
struct LossTerms {
  double loss = 0.0;                ///< cross_entropy + clutter_weight · clutter_similarity
  double cross_entropy = 0.0;       ///< mean over positives
  double clutter_similarity = 0.0;  ///< mean over (background sample, vertex) pairs
  std::int64_t num_positives = 0;   ///< visible vertices inside their maps
  std::int64_t num_dropped = 0;     ///< visible vertices outside their maps
  std::int64_t num_background = 0;  ///< background samples
};

/// Parameters initialised from a neural mesh's vertex and background features (no head).
template <typename Scalar, int Dim>
[[nodiscard]] ContrastiveParameters<Scalar> ParametersFromNeuralMesh(const NeuralMesh<Scalar, Dim>& mesh) {
  DINEMO_CHECK(mesh.vertex_features.rows() == mesh.NumVertices() && mesh.FeatureDim() > 0,
               "ParametersFromNeuralMesh: the mesh has ", mesh.vertex_features.rows(),
               " vertex features for ", mesh.NumVertices(), " vertices");
  ContrastiveParameters<Scalar> p;
  p.vertex_bank = mesh.vertex_features;
  p.background_bank = mesh.background_features;
  if (p.background_bank.rows() == 0) p.background_bank.resize(0, p.vertex_bank.cols());
  return p;
}

/// Writes the trained banks into `mesh` as unit rows (the form NeuralMesh::Check expects).
/// The head, if any, is not part of the mesh: it belongs to the extractor side.
template <typename Scalar, int Dim>
void WriteBanksToNeuralMesh(const ContrastiveParameters<Scalar>& p, NeuralMesh<Scalar, Dim>& mesh) {
  p.Check("WriteBanksToNeuralMesh");
  DINEMO_CHECK(p.NumVertices() == mesh.NumVertices(), "WriteBanksToNeuralMesh: vertex bank has ",
               p.NumVertices(), " rows, the mesh has ", mesh.NumVertices(), " vertices");
  DINEMO_CHECK(Dim == Eigen::Dynamic || Dim == p.FeatureDim(), "WriteBanksToNeuralMesh: bank D = ",
               p.FeatureDim(), " but the mesh type has D = ", Dim);
  mesh.vertex_features = p.vertex_bank;
  mesh.background_features = p.background_bank;
  mesh.Normalize();
}

}  // namespace dinemo::train
