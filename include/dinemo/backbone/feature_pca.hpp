#pragma once
/// \file
/// PCA of dense features: a projection of D_in-dimensional feature pixels onto their D_out
/// principal directions, fitted on the user's own images, to shrink a backbone's output (a
/// DINOv2 map of several blocks, say) before pose estimation.

#include <Eigen/Core>
#include <span>
#include <string>

#include "dinemo/core/feature_map.hpp"

namespace dinemo::backbone {

/// y = basisᵀ (x − mean). The columns of `basis` are orthonormal principal directions by
/// decreasing variance, each signed so that its entry of largest magnitude is positive (so a fit
/// is reproducible whatever the eigen-solver's signs).
struct FeaturePca {
  Eigen::VectorXf mean;      ///< D_in
  Eigen::MatrixXf basis;     ///< D_in × D_out
  Eigen::VectorXf variance;  ///< D_out: the variance of the fitted pixels along each direction

  [[nodiscard]] int InputDim() const { return static_cast<int>(basis.rows()); }
  [[nodiscard]] int OutputDim() const { return static_cast<int>(basis.cols()); }

  /// (h, w, D_in) → (h, w, D_out), the stride kept; with `normalize` every projected pixel is
  /// L2-normalised (all-zero pixels stay zero). Throws dinemo::Error when the map's dimension is
  /// not InputDim().
  [[nodiscard]] FeatureMap<float> Project(const FeatureMap<float>& map, bool normalize) const;
  /// Hex SHA-256 of mean and basis (float bytes): the projection's identity.
  [[nodiscard]] std::string Sha256() const;
  /// Throws dinemo::Error (naming `what`) unless mean, basis and variance have matching sizes and
  /// finite values.
  void Check(const std::string& what) const;
};

/// The PCA of every pixel of `maps` (all of dimension D_in; mean and covariance accumulated in
/// double), keeping `dim` directions (1 ≤ dim ≤ D_in). Throws dinemo::Error for no pixels,
/// mixed dimensions or an out-of-range `dim`.
[[nodiscard]] FeaturePca FitFeaturePca(std::span<const FeatureMap<float>> maps, int dim);

/// A fitted PCA with the identity of the extractor whose maps it was fitted on (without a PCA).
struct FeaturePcaFile {
  FeaturePca pca;
  std::string backbone;  ///< the extractor's Identity()
};

/// The bytes of a `.safetensors` file holding `pca` (docs/formats.md, "Feature PCA"): float32
/// tensors "mean" (D_in), "basis" (D_in, D_out) and "variance" (D_out), and the uint8 tensor
/// "backbone" (the identity's bytes). Write them with io::WriteFileAtomic.
[[nodiscard]] std::string SerializeFeaturePca(const FeaturePca& pca, const std::string& backbone_identity);

/// Reads what SerializeFeaturePca wrote (through ReadSafetensors, an untrusted file). dinemo::Error
/// naming the file and the tensor when one is missing, misshapen or not finite.
[[nodiscard]] FeaturePcaFile ReadFeaturePca(const std::string& path);

}  // namespace dinemo::backbone
