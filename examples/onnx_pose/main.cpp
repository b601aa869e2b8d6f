// image + ONNX backbone + neural mesh → pose (PoseEstimator), wireframe overlay PNG.
//
//   example_onnx_pose MODEL.onnx IMAGE NEURAL_MESH.glb OVERLAY.png [--size HxW] [--focal F]
//       [--mask MASK.png | --segmenter SEG.onnx --seg-size HxW] [--threads N]
//
// --size: the resolution the backbone file was exported for (default 224x224; the image is
// resized to it). --focal: focal length in image pixels (default 3000, NeMo's crops); the principal
// point is the image centre. The mask (any tool's PNG, or an ONNX segmenter) fixes DINeMo's
// foreground. Prints one JSON line: the pose and the time split backbone / pose estimation.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <numbers>
#include <optional>
#include <string>
#include <vector>

#include "dinemo/ceres/pose_estimator.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/neural_mesh_io.hpp"
#include "dinemo/onnx.hpp"

namespace {

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::milli>(b - a).count();
}

std::array<int, 2> ParseSize(const std::string& v) {
  const auto x = v.find('x');
  return {std::stoi(v.substr(0, x)), std::stoi(x == std::string::npos ? v : v.substr(x + 1))};
}

// Nearest-neighbour resample of a mask to h × w (pixel centres mapped back to the source).
dinemo::onnx::ForegroundMask Resample(const dinemo::onnx::ForegroundMask& m, int h, int w) {
  dinemo::onnx::ForegroundMask out{h, w, std::vector<std::uint8_t>(static_cast<std::size_t>(h) * w)};
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c) {
      const int sr = std::min(m.height - 1, static_cast<int>((r + 0.5) * m.height / h));
      const int sc = std::min(m.width - 1, static_cast<int>((c + 0.5) * m.width / w));
      out.data[static_cast<std::size_t>(r) * w + c] = m.At(sr, sc) ? 1 : 0;
    }
  return out;
}

// Draws the projected triangle edges of the mesh at T_cam_obj into an RGB image.
void DrawWireframe(dinemo::io::Image& img, const dinemo::NeuralMesh<float>& nm,
                   const dinemo::PinholeCamera<double>& cam, const dinemo::Rigid3d& T_cam_obj) {
  const auto& mesh = nm.mesh;
  std::vector<Eigen::Vector2d> uv(static_cast<std::size_t>(mesh.NumVertices()));
  std::vector<bool> front(uv.size());
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    const Eigen::Vector3d p = T_cam_obj * mesh.Vertex(i).cast<double>();
    front[i] = p.z() > 1e-6;
    if (front[i]) uv[i] = cam.Project(p);
  }
  auto plot = [&](int x, int y) {
    if (x < 0 || y < 0 || x >= img.width || y >= img.height) return;
    std::uint8_t* px = &img.pixels[(static_cast<std::size_t>(y) * img.width + x) * 3];
    px[0] = 40, px[1] = 255, px[2] = 40;
  };
  for (Eigen::Index f = 0; f < mesh.NumFaces(); ++f)
    for (int e = 0; e < 3; ++e) {
      const int a = mesh.faces(f, e), b = mesh.faces(f, (e + 1) % 3);
      if (!front[a] || !front[b]) continue;
      const Eigen::Vector2d d = uv[b] - uv[a];
      const int n = std::min(4000, static_cast<int>(std::ceil(d.lpNorm<Eigen::Infinity>())) + 1);
      for (int k = 0; k <= n; ++k) {
        const Eigen::Vector2d p = uv[a] + d * (static_cast<double>(k) / n);
        plot(static_cast<int>(std::floor(p.x())), static_cast<int>(std::floor(p.y())));
      }
    }
}

int Usage() {
  std::fprintf(stderr,
               "usage: example_onnx_pose MODEL.onnx IMAGE NEURAL_MESH.glb OVERLAY.png [--size HxW] "
               "[--focal F] [--mask MASK.png | --segmenter SEG.onnx --seg-size HxW] [--threads N]\n");
  return 2;
}

}  // namespace

int main(int argc, char** argv) try {
  if (argc < 5) return Usage();
  dinemo::onnx::OnnxExtractorOptions eo;
  eo.net.model_path = argv[1];
  double focal = 3000.0;
  std::string mask_png, seg_model;
  std::array<int, 2> seg_size{320, 320};
  int threads = 0;
  for (int i = 5; i < argc; ++i) {
    const std::string a = argv[i];
    if (i + 1 >= argc) return Usage();
    const std::string v = argv[++i];
    if (a == "--size") {
      const auto s = ParseSize(v);
      eo.preprocess.input_height = s[0];
      eo.preprocess.input_width = s[1];
    } else if (a == "--focal") {
      focal = std::stod(v);
    } else if (a == "--mask") {
      mask_png = v;
    } else if (a == "--segmenter") {
      seg_model = v;
    } else if (a == "--seg-size") {
      seg_size = ParseSize(v);
    } else if (a == "--threads") {
      threads = std::stoi(v);
    } else {
      return Usage();
    }
  }
  eo.net.threads = threads;
  dinemo::io::Image image = dinemo::io::ReadImage(argv[2], 3);
  const dinemo::NeuralMesh<float> nmesh = dinemo::io::LoadNeuralMesh(argv[3]);
  dinemo::onnx::OnnxExtractor extractor(eo);

  // Foreground mask at image size: a PNG from any tool, or an ONNX segmenter.
  std::optional<dinemo::onnx::ForegroundMask> mask;
  if (!mask_png.empty()) {
    const dinemo::io::Image m = dinemo::io::ReadImage(mask_png, 3);
    mask = Resample(dinemo::onnx::MaskFromImage(m.View()), image.height, image.width);
  } else if (!seg_model.empty()) {
    dinemo::onnx::OnnxSegmenterOptions so;
    so.net.model_path = seg_model;
    so.net.threads = threads;
    so.preprocess.input_height = seg_size[0];
    so.preprocess.input_width = seg_size[1];
    dinemo::onnx::OnnxSegmenter segmenter(so);
    mask = segmenter.Segment(image.View());
  }

  const auto t0 = Clock::now();
  const dinemo::FeatureMap<float> features = extractor.Extract(image.View());
  const auto t1 = Clock::now();

  // Image camera → network input (stretched) → feature grid.
  const int hi = eo.preprocess.input_height, wi = eo.preprocess.input_width;
  const dinemo::PinholeCamera<double> cam_image{focal, focal, image.width / 2.0, image.height / 2.0,
                                                image.width, image.height};
  const double sx = static_cast<double>(wi) / image.width, sy = static_cast<double>(hi) / image.height;
  const dinemo::PinholeCamera<double> cam_input{focal * sx, focal * sy, cam_image.cx * sx,
                                                cam_image.cy * sy, wi, hi};
  const dinemo::PinholeCamera<double> cam_features = cam_input.FeatureMap(extractor.Stride());

  std::vector<std::uint8_t> grid_mask;
  if (mask) grid_mask = Resample(*mask, hi, wi).OnGrid(extractor.Stride()).data;

  dinemo::PoseEstimator<float>::Options po;
  po.num_threads = threads > 0 ? threads : 1;
  dinemo::PoseEstimator<float> estimator(po);
  const dinemo::PoseEstimate pose =
      estimator.Estimate(nmesh, features, cam_features, mask ? &grid_mask : nullptr);
  const auto t2 = Clock::now();

  DrawWireframe(image, nmesh, cam_image, pose.T_cam_obj);
  dinemo::io::WritePng(argv[4], image);
  const double deg = 180.0 / std::numbers::pi;
  std::printf(
      "{\"azimuth_deg\": %.3f, \"elevation_deg\": %.3f, \"theta_deg\": %.3f, \"distance\": %.4f, "
      "\"loss\": %.6g, \"backbone_ms\": %.2f, \"pose_ms\": %.2f, \"mask\": %s, \"overlay\": \"%s\"}\n",
      pose.viewpoint.azimuth * deg, pose.viewpoint.elevation * deg, pose.viewpoint.theta * deg,
      pose.viewpoint.distance, pose.loss, Ms(t0, t1), Ms(t1, t2), mask ? "true" : "false", argv[4]);
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "example_onnx_pose: %s\n", e.what());
  return 1;
}
