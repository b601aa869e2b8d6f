// image + DINOv2 checkpoint (run natively, no Python, no ONNX) + neural mesh → pose.
//
//   example_dinov2_pose CHECKPOINT.pth|.safetensors IMAGE NEURAL_MESH.glb [--focal F] [--threads N]
//
// The image is used at its own size (its last rows and columns beyond a multiple of 14 are
// dropped), so the camera in feature pixels is the image camera divided by the stride.
// --focal: focal length in image pixels (default 3000, NeMo's crops); the principal point is the
// image centre. Prints one JSON line: the pose and the time split backbone / pose estimation.
#include <chrono>
#include <cstdio>
#include <exception>
#include <numbers>
#include <string>

#include "dinemo/backbone.hpp"
#include "dinemo/ceres/pose_estimator.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"

namespace {
using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double, std::milli>(b - a).count(); }

int Usage() {
  std::fprintf(stderr,
               "usage: example_dinov2_pose CHECKPOINT.pth|.safetensors IMAGE NEURAL_MESH.glb [--focal F] "
               "[--threads N]\n");
  return 2;
}
}  // namespace

int main(int argc, char** argv) try {
  if (argc < 4) return Usage();
  double focal = 3000.0;
  int threads = 1;
  for (int i = 4; i < argc; i += 2) {
    if (i + 1 >= argc) return Usage();
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--focal") focal = std::stod(v);
    else if (a == "--threads") threads = std::stoi(v);
    else return Usage();
  }
  dinemo::backbone::Dinov2Options o;
  o.checkpoint_path = argv[1];
  o.threads = threads;
  dinemo::backbone::Dinov2Extractor dino(o);
  const dinemo::io::Image image = dinemo::io::ReadImage(argv[2], 3);
  const dinemo::NeuralMesh<float> mesh = dinemo::io::LoadNeuralMesh(argv[3]);
  DINEMO_CHECK(mesh.FeatureDim() == dino.Dim(), argv[3], ": features of dimension ", mesh.FeatureDim(), ", the backbone gives ",
               dino.Dim());

  const auto t0 = Clock::now();
  const dinemo::FeatureMap<float> features = dino.Extract(image.View());
  const auto t1 = Clock::now();
  const dinemo::PinholeCamera<double> cam{focal, focal, image.width / 2.0, image.height / 2.0, image.width,
                                          image.height};
  dinemo::PoseEstimator<float>::Options po;
  po.num_threads = threads;
  dinemo::PoseEstimator<float> estimator(po);
  const dinemo::PoseEstimate pose = estimator.Estimate(mesh, features, cam.FeatureMap(dino.Stride()), nullptr);
  const auto t2 = Clock::now();

  const double deg = 180.0 / std::numbers::pi;
  std::printf(
      "{\"azimuth_deg\": %.3f, \"elevation_deg\": %.3f, \"theta_deg\": %.3f, \"distance\": %.4f, \"loss\": %.6g, "
      "\"features\": [%d, %d, %d], \"backbone\": \"%s\", \"backbone_ms\": %.2f, \"pose_ms\": %.2f}\n",
      pose.viewpoint.azimuth * deg, pose.viewpoint.elevation * deg, pose.viewpoint.theta * deg,
      pose.viewpoint.distance, pose.loss, features.height(), features.width(), features.dim(),
      dino.Identity().c_str(), Ms(t0, t1), Ms(t1, t2));
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "example_dinov2_pose: %s\n", e.what());
  return 1;
}
