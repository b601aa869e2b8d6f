// The training loop: a neural mesh trained on rendered images with true labels must explain
// held-out images better than the untrained template-view baseline.
#include <catch2/catch.hpp>

#include <random>

#include "colour_fixture.hpp"
#include "dinemo/features/classical_extractor.hpp"
#include "dinemo/train/trainer.hpp"

using namespace dinemo::test;

namespace {
struct Data {
  dinemo::TriangleMesh<double> mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  dinemo::PinholeCamerad cam{1500.0, 1500.0, 168.0, 64.0, 336, 128};  // half of NeMo's car crop
};

// An example labelled with the true projections of the visible vertices.
dinemo::train::TrainingExample MakeExample(const Data& d, ColourRenderer& render,
                                           dinemo::ClassicalExtractor& extractor,
                                           const dinemo::Pascal3DViewpointd& vp, std::uint32_t seed) {
  const auto T = dinemo::ViewpointToPose(vp);
  std::vector<std::uint8_t> rgb;
  render(T, d.cam, rgb);
  dinemo::train::TrainingExample ex;
  ex.features = extractor.Extract(dinemo::ImageViewU8{rgb, d.cam.height, d.cam.width});
  dinemo::RasterBuffers raster;
  dinemo::Rasterize(d.mesh, T, d.cam.FeatureMap(8), dinemo::RasterOptions{}, raster);
  std::vector<std::uint8_t> mask(raster.NumPixels());
  for (std::size_t p = 0; p < mask.size(); ++p) mask[p] = raster.face_id[p] >= 0;
  dinemo::VisibleVerticesByFaces(raster, d.mesh, ex.visible);
  ex.vertex_xy.resize(2 * static_cast<std::size_t>(d.mesh.NumVertices()));
  for (Eigen::Index i = 0; i < d.mesh.NumVertices(); ++i) {
    const Eigen::Vector2d uv = d.cam.Project(Eigen::Vector3d(T * d.mesh.Vertex(i)));
    ex.vertex_xy[2 * i] = static_cast<float>(uv.x());
    ex.vertex_xy[2 * i + 1] = static_cast<float>(uv.y());
  }
  ex.background_pixels = dinemo::train::SampleBackgroundPixels(mask, 5, seed);
  return ex;
}
}  // namespace

TEST_CASE("training lowers the held-out loss below the template-view baseline", "[train][trainer]") {
  Data d;
  ColourRenderer render{d.mesh, PatternColours(d.mesh, false)};
  dinemo::ClassicalExtractor extractor;
  std::mt19937 rng(4);
  std::uniform_real_distribution<double> az(0, 2 * kPi), el(-0.1, 0.5);
  std::vector<dinemo::train::TrainingExample> train, held_out;
  for (int i = 0; i < 24; ++i) train.push_back(MakeExample(d, render, extractor, {az(rng), el(rng), 0.0, 5.0}, i));
  for (int i = 0; i < 6; ++i) held_out.push_back(MakeExample(d, render, extractor, {az(rng), el(rng), 0.0, 5.0}, 100 + i));

  const auto templ = dinemo::train::BuildTemplateFeatures(d.mesh, dinemo::train::DefaultTemplateViews(12), d.cam,
                                                          extractor, render);
  dinemo::train::ContrastiveParameters<float> params;
  params.vertex_bank = dinemo::train::BaselineVertexFeatures(templ);
  params.background_bank = dinemo::train::ContrastiveParameters<float>::Random(1, 8, templ.Dim(), 0, 3).background_bank;
  REQUIRE(params.vertex_bank.rowwise().norm().minCoeff() == Approx(1.0f).epsilon(1e-5));

  dinemo::train::TrainingOptions o;
  o.epochs = 8;
  o.batch_size = 6;
  o.loss.exclusion_radius_px = 24;  // half-size crop: half of NeMo's 48 px
  dinemo::train::PartContrastiveLoss<float> eval_loss(o.loss);
  auto held_loss = [&](const dinemo::train::ContrastiveParameters<float>& p) {
    std::vector<dinemo::train::ContrastiveSample<float>> s;
    for (const auto& ex : held_out) s.push_back(ex.Sample());
    return eval_loss.Evaluate(p, s).cross_entropy;
  };
  const double baseline = held_loss(params);
  std::vector<double> curve;
  dinemo::train::Train(params, train, o, [&](const dinemo::train::TrainingStep& s) {
    curve.push_back(s.terms.loss);
    return true;
  });
  const double trained = held_loss(params);
  INFO("held-out cross-entropy: baseline " << baseline << ", trained " << trained);
  CHECK(curve.size() == 8u * 4u);
  CHECK(curve.back() < curve.front());
  CHECK(trained < 0.8 * baseline);
  params.Check("trained");
}

TEST_CASE("TrainingOptions are checked", "[train][trainer]") {
  dinemo::train::TrainingOptions o;
  o.batch_size = 0;
  CHECK_THROWS_WITH(o.Check(), Catch::Contains("batch_size"));
  o = {};
  o.momentum_update = true;
  CHECK_THROWS_WITH(o.Check(), Catch::Contains("bank_gradients"));
}
