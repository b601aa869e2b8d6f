// image → ONNX backbone (OpenCV DNN) → .npy feature map (H/14, W/14, D), float32, channel-last:
// the layout `dinemo estimate --features` reads.
//
//   example_onnx_features MODEL.onnx IMAGE.png OUT.npy [--size HxW] [--stride 14] [--raw]
//                         [--threads N] [--bgr]
//
// --size is the resolution the ONNX file was exported for (scripts/export_dinov2_onnx.py writes
// one file per resolution; default 224x224); the image is resized to it. --raw keeps the features
// unnormalised.
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "dinemo/io/image_io.hpp"
#include "dinemo/io/npy.hpp"
#include "dinemo/onnx/onnx_extractor.hpp"

namespace {
int Usage() {
  std::fprintf(stderr,
               "usage: example_onnx_features MODEL.onnx IMAGE OUT.npy [--size HxW] [--stride S] "
               "[--raw] [--threads N] [--bgr]\n");
  return 2;
}
}  // namespace

int main(int argc, char** argv) try {
  if (argc < 4) return Usage();
  dinemo::onnx::OnnxExtractorOptions opt;
  opt.net.model_path = argv[1];
  for (int i = 4; i < argc; ++i) {
    const std::string a = argv[i];
    const bool has_value = i + 1 < argc;
    if (a == "--size" && has_value) {
      const std::string v = argv[++i];
      const auto x = v.find('x');
      opt.preprocess.input_height = std::stoi(v.substr(0, x));
      opt.preprocess.input_width = std::stoi(x == std::string::npos ? v : v.substr(x + 1));
    } else if (a == "--stride" && has_value) {
      opt.preprocess.stride = std::stoi(argv[++i]);
    } else if (a == "--threads" && has_value) {
      opt.net.threads = std::stoi(argv[++i]);
    } else if (a == "--raw") {
      opt.normalize = false;
    } else if (a == "--bgr") {
      opt.preprocess.channels = dinemo::onnx::ChannelOrder::kBGR;
    } else {
      return Usage();
    }
  }
  dinemo::onnx::OnnxExtractor extractor(opt);
  const dinemo::io::Image image = dinemo::io::ReadImage(argv[2], /*desired_channels=*/3);
  const dinemo::FeatureMap<float> features = extractor.Extract(image.View());
  dinemo::io::WriteFeatureMapNpy(argv[3], features);
  std::printf("%s: %dx%d image -> features %dx%dx%d (stride %d) -> %s\n", argv[1], image.height,
              image.width, features.height(), features.width(), features.dim(), features.stride(),
              argv[3]);
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "example_onnx_features: %s\n", e.what());
  return 1;
}
