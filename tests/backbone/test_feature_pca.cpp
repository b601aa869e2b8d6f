// FeaturePca against numpy's eigh (tests/oracles/numpy_pca.py), and the DINOv2 extractor with a
// projection fitted on its own features.
#include <catch2/catch.hpp>

#include <Eigen/QR>
#include <cmath>
#include <cstring>
#include <fstream>
#include <random>

#include "dinemo/backbone/dinov2.hpp"
#include "dinemo/backbone/feature_pca.hpp"
#include "dinemo/core/error.hpp"
#include "torch_oracle.hpp"

namespace {

std::vector<double> ReadF64(const std::filesystem::path& p) {
  const auto b = dinemo::test::ReadBytes(p);
  std::vector<double> v(b.size() / 8);
  std::memcpy(v.data(), b.data(), v.size() * 8);
  return v;
}

bool HaveNumpy() {
  if (std::system((dinemo::test::Python() + " -c 'import numpy' >/dev/null 2>&1").c_str()) == 0) return true;
  std::cerr << "\n*** SKIPPED: " << dinemo::test::Python() << " cannot import numpy; the PCA oracle did not run ***\n";
  return false;
}

}  // namespace

TEST_CASE("FitFeaturePca matches numpy's eigen-decomposition", "[backbone][pca][oracle]") {
  if (!HaveNumpy()) return;
  // Anisotropic data with well separated variances, rotated and offset, over three maps.
  const int dim = 12, k = 5;
  std::mt19937 rng(21);
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::MatrixXd a(dim, dim);
  for (Eigen::Index i = 0; i < a.size(); ++i) a.data()[i] = n(rng);
  const Eigen::MatrixXd rotation = Eigen::HouseholderQR<Eigen::MatrixXd>(a).householderQ();
  std::vector<dinemo::FeatureMap<float>> maps;
  std::vector<float> all;
  for (const auto& [h, w] : {std::pair{7, 9}, std::pair{5, 4}, std::pair{11, 6}}) {
    dinemo::FeatureMap<float> m(h, w, dim, 14);
    for (std::size_t p = 0; p < m.NumPixels(); ++p) {
      Eigen::VectorXd z(dim);
      for (int j = 0; j < dim; ++j) z[j] = n(rng) * (4.0 / (1 + j)) + 0.3 * j;
      m.At(static_cast<int>(p) / w, static_cast<int>(p) % w) = (rotation * z).cast<float>();
    }
    all.insert(all.end(), m.values().begin(), m.values().end());
    maps.push_back(std::move(m));
  }
  const auto dir = dinemo::test::ScratchDir("feature_pca");
  {
    std::ofstream out(dir / "x.f32", std::ios::binary);
    out.write(reinterpret_cast<const char*>(all.data()), static_cast<std::streamsize>(all.size() * 4));
  }
  const int pixels = static_cast<int>(all.size()) / dim;
  dinemo::test::RunOracle("numpy_pca.py", dinemo::test::Quoted(dir) + " " + std::to_string(pixels) + " " +
                                            std::to_string(dim) + " " + std::to_string(k));
  const auto pca = dinemo::backbone::FitFeaturePca(maps, k);
  REQUIRE(pca.InputDim() == dim);
  REQUIRE(pca.OutputDim() == k);
  const auto mean = ReadF64(dir / "mean.f64"), basis = ReadF64(dir / "basis.f64"), var = ReadF64(dir / "var.f64"),
             proj = ReadF64(dir / "proj.f64");
  for (int i = 0; i < dim; ++i) CHECK(pca.mean[i] == Approx(mean[static_cast<std::size_t>(i)]).margin(1e-5));
  for (int j = 0; j < k; ++j) {
    CHECK(pca.variance[j] == Approx(var[static_cast<std::size_t>(j)]).epsilon(1e-5));
    for (int i = 0; i < dim; ++i)
      CHECK(pca.basis(i, j) == Approx(basis[static_cast<std::size_t>(i) * k + j]).margin(1e-5));
  }
  // The projection of the first map, unnormalised.
  const auto y = pca.Project(maps[0], false);
  CHECK(y.dim() == k);
  CHECK(y.stride() == 14);
  for (std::size_t i = 0; i < y.values().size(); ++i) CHECK(y.values()[i] == Approx(proj[i]).margin(1e-4));
  CHECK_THROWS_WITH(pca.Project(dinemo::FeatureMap<float>(2, 2, 3), false), Catch::Contains("dimension 3"));
  CHECK_THROWS_WITH(dinemo::backbone::FitFeaturePca(maps, dim + 1), Catch::Contains("dim 13 is outside [1, 12]"));
}

TEST_CASE("Dinov2Extractor with a PCA fitted on its own features", "[backbone][pca][dinov2]") {
  if (!dinemo::test::HaveTorch("the DINOv2 PCA test")) return;
  const auto dir = dinemo::test::ScratchDir("dinov2_pca");
  dinemo::test::RunOracle("torch_dinov2.py", dinemo::test::Quoted(dir) + " --no-outputs");
  dinemo::backbone::Dinov2Options o;
  o.checkpoint_path = (dir / "model.pth").string();
  o.heads = 2;
  o.blocks = {0, 1};
  dinemo::backbone::Dinov2Extractor plain(o);
  std::vector<std::uint8_t> px(112 * 168 * 3);
  std::mt19937 rng(4);
  std::vector<dinemo::FeatureMap<float>> maps;
  for (int i = 0; i < 2; ++i) {
    for (auto& v : px) v = static_cast<std::uint8_t>(rng());
    maps.push_back(plain.Extract({px, 112, 168}));
  }
  auto pca = std::make_shared<const dinemo::backbone::FeaturePca>(dinemo::backbone::FitFeaturePca(maps, 16));
  o.pca = pca;
  dinemo::backbone::Dinov2Extractor projected(o);
  CHECK(projected.Dim() == 16);
  CHECK(projected.Identity().find(":pca=16@" + pca->Sha256().substr(0, 16)) != std::string::npos);
  const auto f = projected.Extract({px, 112, 168});
  const auto want = pca->Project(maps.back(), true);
  CHECK(f.dim() == 16);
  CHECK(std::equal(f.values().begin(), f.values().end(), want.values().begin(), want.values().end()));
  CHECK(projected.UnprojectedIdentity() == plain.Identity());
  // SetPca on the plain extractor is the same extractor as one built with the PCA; null undoes it.
  plain.SetPca(pca);
  CHECK(plain.Identity() == projected.Identity());
  CHECK(plain.Dim() == 16);
  const auto g = plain.Extract({px, 112, 168});
  CHECK(std::equal(g.values().begin(), g.values().end(), f.values().begin(), f.values().end()));
  plain.SetPca(nullptr);
  CHECK(plain.Identity() == projected.UnprojectedIdentity());
  CHECK(plain.Dim() == 128);
  o.blocks = {1};
  CHECK_THROWS_WITH(dinemo::backbone::Dinov2Extractor(o), Catch::Contains("pca takes features of dimension 128"));
  o.pca = nullptr;
  dinemo::backbone::Dinov2Extractor last(o);
  CHECK_THROWS_WITH(last.SetPca(pca), Catch::Contains("pca takes features of dimension 128, the blocks give 64"));
  CHECK(last.Dim() == 64);  // unchanged
}

TEST_CASE("SerializeFeaturePca and ReadFeaturePca round-trip exactly and refuse bad files", "[backbone][pca]") {
  std::mt19937 rng(11);
  std::normal_distribution<float> n(0.0f, 1.0f);
  dinemo::backbone::FeaturePca pca;
  pca.mean = Eigen::VectorXf::NullaryExpr(7, [&] { return n(rng); });
  pca.basis = Eigen::MatrixXf::NullaryExpr(7, 3, [&] { return n(rng); });
  pca.variance.resize(3);
  pca.variance << 3.0f, 2.0f, 0.5f;
  const auto dir = dinemo::test::ScratchDir("pca_file");
  const auto write = [&](const std::string& name, const std::string& bytes) {
    std::ofstream(dir / name, std::ios::binary) << bytes;
    return (dir / name).string();
  };
  const std::string bytes = dinemo::backbone::SerializeFeaturePca(pca, "dinov2:model@0123:blocks=11");
  const auto back = dinemo::backbone::ReadFeaturePca(write("p.safetensors", bytes));
  CHECK(back.backbone == "dinov2:model@0123:blocks=11");
  CHECK(back.pca.mean == pca.mean);
  CHECK(back.pca.basis == pca.basis);  // row-major in the file, column-major here: same values
  CHECK(back.pca.variance == pca.variance);
  CHECK(back.pca.Sha256() == pca.Sha256());
  // A NaN in the basis: the last float of the basis' bytes, which precede mean and variance.
  std::string bad = bytes;
  const float nan = std::nanf("");
  std::memcpy(bad.data() + bad.size() - 4 * (7 + 3) - 4, &nan, 4);
  CHECK_THROWS_WITH(dinemo::backbone::ReadFeaturePca(write("nan.safetensors", bad)), Catch::Contains("non-finite"));
  CHECK_THROWS_WITH(dinemo::backbone::SerializeFeaturePca(pca, ""), Catch::Contains("no backbone identity"));
}
