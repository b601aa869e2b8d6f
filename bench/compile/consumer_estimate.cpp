// The consumer translation unit whose compile time docs/benchmarks.md records (scripts/bench_compile):
// the estimator's umbrella and one Estimate call, header-only or against dinemo::ceres_static.
#include <dinemo/ceres.hpp>

dinemo::PoseEstimate EstimateOnce(const dinemo::NeuralMesh<float>& nmesh, const dinemo::FeatureMap<float>& features,
                                  const dinemo::PinholeCamera<double>& camera) {
  dinemo::PoseEstimator<float> estimator;
  return estimator.Estimate(nmesh, features, camera);
}
