// PCA of dense features (include/dinemo/backbone/feature_pca.hpp).
#include "dinemo/backbone/feature_pca.hpp"

#include <Eigen/Eigenvalues>
#include <cmath>
#include <cstdint>
#include <bit>
#include <cstring>
#include <nlohmann/json.hpp>

#include "dinemo/backbone/checkpoint.hpp"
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

std::string SerializeFeaturePca(const FeaturePca& pca, const std::string& backbone_identity) {
  pca.Check("SerializeFeaturePca");
  DINEMO_CHECK(!backbone_identity.empty(), "SerializeFeaturePca: no backbone identity");
  // Row-major (D_in, D_out): the file's C order.
  const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> basis = pca.basis;
  struct Part {
    const char* name;
    const char* dtype;
    std::vector<std::int64_t> shape;
    const void* data;
    std::size_t bytes;
  };
  const std::vector<Part> parts = {
      {"backbone", "U8", {static_cast<std::int64_t>(backbone_identity.size())}, backbone_identity.data(),
       backbone_identity.size()},
      {"basis", "F32", {basis.rows(), basis.cols()}, basis.data(), static_cast<std::size_t>(basis.size()) * 4},
      {"mean", "F32", {pca.mean.size()}, pca.mean.data(), static_cast<std::size_t>(pca.mean.size()) * 4},
      {"variance", "F32", {pca.variance.size()}, pca.variance.data(), static_cast<std::size_t>(pca.variance.size()) * 4},
  };
  static_assert(std::endian::native == std::endian::little, "safetensors data are little-endian");
  nlohmann::json header;
  header["__metadata__"] = {{"format", "dinemo feature pca"}};
  std::size_t at = 0;
  for (const Part& p : parts) {
    header[p.name] = {{"dtype", p.dtype}, {"shape", p.shape}, {"data_offsets", {at, at + p.bytes}}};
    at += p.bytes;
  }
  std::string text = header.dump();
  text.append((8 - text.size() % 8) % 8, ' ');
  std::string out(8, '\0');
  const std::uint64_t n = text.size();
  std::memcpy(out.data(), &n, 8);
  out += text;
  for (const Part& p : parts) out.append(static_cast<const char*>(p.data), p.bytes);
  return out;
}

FeaturePcaFile ReadFeaturePca(const std::string& path) {
  const TensorDict t = ReadSafetensors(path);
  const auto get = [&](const char* name) -> const CheckpointTensor& {
    const auto it = t.find(name);
    DINEMO_CHECK(it != t.end(), path, ": no tensor '", name, "' (not a feature PCA written by dinemo pca)");
    return it->second;
  };
  const CheckpointTensor& mean = get("mean");
  const CheckpointTensor& basis = get("basis");
  const CheckpointTensor& variance = get("variance");
  const CheckpointTensor& backbone = get("backbone");
  DINEMO_CHECK(mean.shape.size() == 1 && basis.shape.size() == 2 && variance.shape.size() == 1 &&
                   basis.shape[0] == mean.shape[0] && basis.shape[1] == variance.shape[0] && basis.shape[1] >= 1 &&
                   basis.shape[1] <= basis.shape[0],
               path, ": tensors 'mean', 'basis' and 'variance' must be (D_in,), (D_in, D_out) and (D_out,) with ",
               "1 ≤ D_out ≤ D_in");
  DINEMO_CHECK(backbone.dtype == "uint8" && backbone.shape.size() == 1 && !backbone.values.empty(), path,
               ": tensor 'backbone' must be the extractor identity's bytes (uint8)");
  FeaturePcaFile f;
  const auto d_in = static_cast<Eigen::Index>(basis.shape[0]), d_out = static_cast<Eigen::Index>(basis.shape[1]);
  f.pca.mean = Eigen::Map<const Eigen::VectorXf>(mean.values.data(), d_in);
  f.pca.basis = Eigen::Map<const Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      basis.values.data(), d_in, d_out);
  f.pca.variance = Eigen::Map<const Eigen::VectorXf>(variance.values.data(), d_out);
  f.pca.Check(path);
  for (const float c : backbone.values) f.backbone.push_back(static_cast<char>(static_cast<unsigned char>(c)));
  return f;
}

}  // namespace dinemo::backbone
