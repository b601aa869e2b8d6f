// A compile-time deployment: PoseEstimator<float, 128> (features as fixed-size Eigen rows)
// instantiated here from pose_estimator.ipp, against the library's PoseEstimator<float, Dynamic>.
#include <catch2/catch.hpp>

#include "dinemo/ceres/pose_estimator.hpp"
#include "dinemo/ceres/pose_estimator.ipp"
#include "dinemo/core/rotation_metrics.hpp"
#include "dinemo/synth/feature_dataset.hpp"

namespace {

using namespace dinemo;

NeuralMesh<float, 128> Fixed(const NeuralMesh<float>& m) {
  NeuralMesh<float, 128> out;
  out.mesh = m.mesh;
  out.vertex_features = m.vertex_features;
  out.background_features = m.background_features;
  out.category = m.category;
  return out;
}

}  // namespace

TEST_CASE("PoseEstimator<float, 128> gives the poses of PoseEstimator<float, Eigen::Dynamic>", "[ceres][estimator]") {
  synth::SynthFeatureOptions so;
  so.seed = 11;
  REQUIRE(so.features.dim == 128);
  const synth::SynthFeatureGenerator gen(so);
  const NeuralMesh<float, 128> fixed = Fixed(gen.neural_mesh());
  for (const bool polish : {false, true}) {
    PoseEstimator<>::Options o;
    o.dense_polish_iterations = polish ? 3 : 0;
    PoseEstimator<float, Eigen::Dynamic> dynamic_estimator(o);
    PoseEstimator<float, 128> fixed_estimator(o);
    for (int i = 0; i < 4; ++i) {
      const auto s = gen.Generate(i, synth::OcclusionLevel::kL1);
      const PoseEstimate a = dynamic_estimator.Estimate(gen.neural_mesh(), s.features, so.FeatureCamera(), &s.mask);
      const PoseEstimate b = fixed_estimator.Estimate(fixed, s.features, so.FeatureCamera(), &s.mask);
      CAPTURE(i, polish, a.loss, b.loss);
      // Fixed-size dot products may sum in another order: equal up to rounding, not bit for bit.
      CHECK(b.loss == Approx(a.loss).epsilon(1e-6));
      CHECK(GeodesicError(a.T_cam_obj.RotationMatrix(), b.T_cam_obj.RotationMatrix()) < 1e-5);
      CHECK((a.T_cam_obj.translation() - b.T_cam_obj.translation()).norm() < 1e-5);
      CHECK(b.covariance.allFinite() == a.covariance.allFinite());
    }
  }
}
