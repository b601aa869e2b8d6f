// One PoseEstimator::Estimate call the way a downstream project makes it: a cuboid neural mesh
// with seeded unit features, its feature map rendered at a known pose (barycentric mix of the
// vertex features, one background feature elsewhere), the pose recovered. Exits non-zero when the
// rotation error exceeds 5 degrees. Built header-only and against dinemo::ceres_static.
#include <dinemo/ceres.hpp>
#include <dinemo/core.hpp>
#include <dinemo/render.hpp>

#include <cstdio>
#include <random>

int main() {
  dinemo::NeuralMesh<float> nm;
  nm.mesh = dinemo::BuildCuboidTemplate<float>(dinemo::CarBox(), 600);
  const Eigen::Index n = nm.NumVertices(), d = 32;
  std::mt19937 rng(7);
  std::normal_distribution<float> g;
  nm.vertex_features.resize(n, d);
  nm.background_features.resize(4, d);
  for (Eigen::Index i = 0; i < n; ++i)
    for (Eigen::Index k = 0; k < d; ++k) nm.vertex_features(i, k) = g(rng);
  for (Eigen::Index i = 0; i < 4; ++i)
    for (Eigen::Index k = 0; k < d; ++k) nm.background_features(i, k) = g(rng);
  nm.Normalize();

  const dinemo::PinholeCamerad camera{300, 300, 42, 16, 84, 32};
  const dinemo::Pascal3DViewpointd truth{0.8, 0.25, 0.05, 5.0};
  const dinemo::Rigid3d T = dinemo::ViewpointToPose(truth);
  dinemo::RasterBuffers raster;
  dinemo::Rasterize<float>(nm.mesh, T.Cast<float>(), camera.Cast<float>(), {}, raster);
  dinemo::RowMajorMatrixX<float> mixed(static_cast<Eigen::Index>(raster.NumPixels()), d);
  dinemo::Interpolate(raster, nm.mesh.faces, nm.vertex_features, mixed);
  dinemo::FeatureMap<float> features(camera.height, camera.width, static_cast<int>(d));
  for (std::size_t p = 0; p < raster.NumPixels(); ++p) {
    const auto ip = static_cast<Eigen::Index>(p);
    Eigen::VectorXf f = raster.face_id[p] >= 0 ? Eigen::VectorXf(mixed.row(ip).transpose())
                                               : Eigen::VectorXf(nm.background_features.row(0).transpose());
    f.normalize();
    for (Eigen::Index k = 0; k < d; ++k) features.data()[p * static_cast<std::size_t>(d) + static_cast<std::size_t>(k)] = f[k];
  }

  dinemo::PoseEstimator<float> estimator;
  const dinemo::PoseEstimate e = estimator.Estimate(nm, features, camera);
  const double error = dinemo::GeodesicError(e.T_cam_obj.RotationMatrix(), T.RotationMatrix()) * 180.0 / 3.14159265358979;
  std::printf("consumer_pose (%s): azimuth %.3f (true %.3f), rotation error %.3f deg, loss %.4f\n",
#if defined(DINEMO_STATIC_LIBRARY)
              "static",
#else
              "header-only",
#endif
              e.viewpoint.azimuth, truth.azimuth, error, e.loss);
  return error < 5.0 ? 0 : 1;
}
