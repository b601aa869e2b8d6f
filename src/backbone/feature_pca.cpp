// PCA of dense features (include/dinemo/backbone/feature_pca.hpp).
#include "dinemo/backbone/feature_pca.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>

#include "dinemo/backbone/sha256.hpp"
#include "dinemo/core/error.hpp"

namespace dinemo::backbone {

FeaturePca FitFeaturePca(std::span<const FeatureMap<float>> maps, int dim) {
  DINEMO_CHECK(!maps.empty(), "FitFeaturePca: no feature maps");
  const int d_in = maps.front().dim();
  std::size_t pixels = 0;
  for (const auto& m : maps) {
    DINEMO_CHECK(m.dim() == d_in, "FitFeaturePca: maps of dimension ", d_in, " and ", m.dim());
    pixels += m.NumPixels();
  }
  DINEMO_CHECK(pixels > 0, "FitFeaturePca: the maps hold no pixel");
  DINEMO_CHECK(dim >= 1 && dim <= d_in, "FitFeaturePca: dim ", dim, " is outside [1, ", d_in, "]");
  Eigen::VectorXd mean = Eigen::VectorXd::Zero(d_in);
  for (const auto& m : maps) mean += m.Matrix().cast<double>().colwise().sum().transpose();
  mean /= static_cast<double>(pixels);
  Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(d_in, d_in);
  for (const auto& m : maps) {
    const Eigen::MatrixXd x = m.Matrix().cast<double>().rowwise() - mean.transpose();
    cov.selfadjointView<Eigen::Lower>().rankUpdate(x.transpose());
  }
  cov = cov.selfadjointView<Eigen::Lower>();
  cov /= static_cast<double>(pixels);
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(cov);
  DINEMO_CHECK(eig.info() == Eigen::Success, "FitFeaturePca: the eigen-decomposition failed");
  FeaturePca pca;
  pca.mean = mean.cast<float>();
  pca.basis.resize(d_in, dim);
  pca.variance.resize(dim);
  for (int k = 0; k < dim; ++k) {  // eigenvalues ascend: take them from the end
    const int src = d_in - 1 - k;
    Eigen::VectorXd v = eig.eigenvectors().col(src);
    Eigen::Index at = 0;
    v.cwiseAbs().maxCoeff(&at);
    if (v[at] < 0) v = -v;
    pca.basis.col(k) = v.cast<float>();
    pca.variance[k] = static_cast<float>(std::max(0.0, eig.eigenvalues()[src]));
  }
  return pca;
}

FeatureMap<float> FeaturePca::Project(const FeatureMap<float>& map, bool normalize) const {
  DINEMO_CHECK(map.dim() == InputDim(), "FeaturePca::Project: a map of dimension ", map.dim(),
               ", the projection takes ", InputDim());
  FeatureMap<float> out(map.height(), map.width(), OutputDim(), map.stride());
  out.Matrix().noalias() = (map.Matrix().rowwise() - mean.transpose()) * basis;
  if (normalize) out.Normalize();
  return out;
}

std::string FeaturePca::Sha256() const {
  backbone::Sha256 h;
  h.Update({reinterpret_cast<const std::uint8_t*>(mean.data()), static_cast<std::size_t>(mean.size()) * sizeof(float)});
  h.Update({reinterpret_cast<const std::uint8_t*>(basis.data()), static_cast<std::size_t>(basis.size()) * sizeof(float)});
  return h.HexDigest();
}

void FeaturePca::Check(const std::string& what) const {
  DINEMO_CHECK(basis.rows() > 0 && basis.cols() > 0 && mean.size() == basis.rows() && variance.size() == basis.cols(),
               what, ": PCA of mean ", mean.size(), ", basis ", basis.rows(), "×", basis.cols(), " and variance ",
               variance.size(), " does not fit together");
  DINEMO_CHECK(mean.allFinite() && basis.allFinite() && variance.allFinite(), what, ": PCA holds a non-finite value");
}

}  // namespace dinemo::backbone
