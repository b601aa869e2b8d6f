// Pseudo-correspondences: template features, raw matching, bidirectional refinement.
#include <catch2/catch.hpp>

#include <numbers>

#include "dinemo/core.hpp"
#include "dinemo/features/classical_extractor.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "dinemo/train/pseudo_labels.hpp"
#include "colour_fixture.hpp"

using namespace dinemo::test;

TEST_CASE("template features hold unit features of visible vertices only", "[train][pseudo]") {
  Setup s;
  ColourRenderer render{s.mesh, PatternColours(s.mesh, false)};
  dinemo::ClassicalExtractor extractor;
  const auto views = dinemo::train::DefaultTemplateViews(6);
  const auto tf = dinemo::train::BuildTemplateFeatures(s.mesh, views, s.cam, extractor, render);
  REQUIRE(tf.NumViews() == 18);
  REQUIRE(tf.features.rows() == 18 * 1024);
  REQUIRE(tf.Dim() == dinemo::ClassicalExtractor::kDim);
  int visible = 0;
  for (std::size_t r = 0; r < tf.visible.size(); ++r) {
    const double n = tf.features.row(static_cast<Eigen::Index>(r)).norm();
    if (tf.visible[r]) {
      ++visible;
      REQUIRE(n == Approx(1.0).epsilon(1e-5));
    } else {
      REQUIRE(n == 0.0);
    }
  }
  // From any view of a box at most three faces are seen: under 3/6 + grid edges of the vertices.
  CHECK(visible > 0);
  CHECK(visible < static_cast<int>(tf.visible.size()) * 6 / 10);
}

TEST_CASE("pseudo-labels of a rendered template land on the true projections", "[train][pseudo]") {
  Setup s;
  ColourRenderer render{s.mesh, PatternColours(s.mesh, false)};
  dinemo::ClassicalExtractor extractor;
  const auto tf = dinemo::train::BuildTemplateFeatures(s.mesh, dinemo::train::DefaultTemplateViews(12), s.cam,
                                                       extractor, render);
  dinemo::train::PseudoLabelWorkspace ws;
  double raw_acc = 0, bi_acc = 0;
  int n = 0;
  for (double az_deg : {20.0, 75.0, 140.0, 200.0, 260.0, 320.0}) {
    const dinemo::Pascal3DViewpointd vp{az_deg * kPi / 180, 10 * kPi / 180, 0.05, 5.0};
    const auto T = dinemo::ViewpointToPose(vp);
    std::vector<std::uint8_t> rgb;
    render(T, s.cam, rgb);
    const auto fm = extractor.Extract(dinemo::ImageViewU8{rgb, s.cam.height, s.cam.width});
    // Foreground mask from the silhouette at feature resolution.
    dinemo::RasterBuffers raster;
    dinemo::Rasterize(s.mesh, T, s.cam.FeatureMap(8), dinemo::RasterOptions{}, raster);
    std::vector<std::uint8_t> mask(raster.NumPixels());
    for (std::size_t p = 0; p < mask.size(); ++p) mask[p] = raster.face_id[p] >= 0;
    for (bool bi : {false, true}) {
      dinemo::train::PseudoLabelOptions o;
      o.bidirectional = bi;
      const dinemo::train::PseudoLabeller labeller(tf, o);
      const auto labels = labeller.Label(fm, &mask, ws);
      REQUIRE(labels.NumLabelled() > 20);
      const auto q = dinemo::train::EvaluatePseudoLabels(labels, s.mesh, T, s.cam, 8, 8.0);
      (bi ? bi_acc : raw_acc) += q.Accuracy();
      if (bi) {
        // The vote lands in the bin of the true azimuth (or a neighbour).
        const int truth = labeller.AzimuthBin(vp.azimuth);
        const int d = std::abs(labels.voted_bin - truth);
        CHECK(std::min(d, o.num_azimuth_bins - d) <= 1);
      }
    }
    ++n;
  }
  raw_acc /= n;
  bi_acc /= n;
  INFO("raw " << raw_acc << " bidirectional " << bi_acc);
  CHECK(raw_acc > 0.3);
  CHECK(bi_acc >= raw_acc);
}

TEST_CASE("PseudoLabeller rejects mismatched inputs", "[train][pseudo]") {
  dinemo::train::TemplateFeatures tf;
  tf.views = {dinemo::Pascal3DViewpointd{}};
  tf.num_vertices = 2;
  tf.features = dinemo::train::RowMatrixf::Zero(2, 4);
  tf.visible = {1, 1};
  dinemo::train::PseudoLabelOptions bad;
  bad.num_azimuth_bins = 0;
  CHECK_THROWS_WITH(dinemo::train::PseudoLabeller(tf, bad), Catch::Contains("num_azimuth_bins"));
  const dinemo::train::PseudoLabeller ok(tf, {});
  dinemo::train::PseudoLabelWorkspace ws;
  CHECK_THROWS_WITH(ok.Label(dinemo::FeatureMap<float>(2, 2, 3), nullptr, ws), Catch::Contains("dimension 3"));
  std::vector<std::uint8_t> mask(3, 1);
  CHECK_THROWS_WITH(ok.Label(dinemo::FeatureMap<float>(2, 2, 4), &mask, ws), Catch::Contains("mask has 3"));
}
