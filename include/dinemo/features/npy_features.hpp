#pragma once
/// \file
/// Feature maps computed elsewhere (e.g. DINOv2 or SD-DINO in PyTorch), one `.npy` per image,
/// served through the FeatureExtractor concept.
///
/// features/ stays header-only and Eigen-only, so the file reader is injected: pass
/// `&dinemo::io::ReadFeatureMapNpy` (dinemo::io, include/dinemo/io/npy.hpp) or any callable
/// `(path, bool channels_first) -> FeatureMap<float>`:
///
///     dinemo::NpyFeatures feats("features/", {.stride = 14, .channels_first = true},
///                               &dinemo::io::ReadFeatureMapNpy);
///     feats.Select("0007");                  // next Extract reads features/0007.npy
///     auto fm = feats.Extract(image);        // checked against the image size
///
/// An extractor sees only pixels, so which file belongs to an image is said with Select() (the
/// dataset loop knows the image id); Extract without a selection is an error, never a guess.

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <utility>

#include "dinemo/core/error.hpp"
#include "dinemo/core/image.hpp"
#include "dinemo/core/feature_map.hpp"

namespace dinemo {

struct NpyFeaturesOptions {
  int stride = 14;              ///< image pixels per feature pixel (DINOv2: 14; NeMo: 8)
  int dim = 0;                  ///< expected D; 0 = take it from the first file read
  bool channels_first = false;  ///< files hold (D, H, W) (PyTorch's layout) instead of (H, W, D)
  bool normalize = true;        ///< L2-normalise every pixel after reading (backbones are not unit)
  /// Allowed difference, in feature pixels, between the map size and floor(image size / stride)
  /// (backbones pad or crop differently); −1 skips the check.
  int size_tolerance = 1;
  std::string suffix = ".npy";

  void Check(std::string_view source = "NpyFeaturesOptions") const {
    DINEMO_CHECK(stride > 0, source, ".stride must be positive, got ", stride);
    DINEMO_CHECK(dim >= 0, source, ".dim must be >= 0, got ", dim);
    DINEMO_CHECK(size_tolerance >= -1, source, ".size_tolerance must be >= -1, got ",
                 size_tolerance);
  }
};

class NpyFeatures {
 public:
  using Options = NpyFeaturesOptions;
  using Loader = std::function<FeatureMap<float>(const std::filesystem::path&, bool)>;

  NpyFeatures(std::filesystem::path directory, Options options, Loader loader)
      : dir_(std::move(directory)), options_(std::move(options)), loader_(std::move(loader)),
        dim_(options_.dim) {
    options_.Check();
    DINEMO_CHECK(static_cast<bool>(loader_), "NpyFeatures: no loader given");
  }

  [[nodiscard]] int Stride() const { return options_.stride; }
  /// D: the configured one, else that of the first file read (0 before any).
  [[nodiscard]] int Dim() const { return dim_; }
  [[nodiscard]] const Options& options() const { return options_; }

  /// The file the next Extract() reads: `<directory>/<image_id><suffix>`.
  void Select(std::string_view image_id) { selected_ = dir_ / (std::string(image_id) + options_.suffix); }
  void SelectFile(std::filesystem::path file) { selected_ = std::move(file); }

  /// Reads the selected file and checks it against `image` (size within the tolerance). The
  /// selection is consumed, so a stale file is never served for the next image.
  [[nodiscard]] FeatureMap<float> Extract(const ImageViewU8& image) { return ExtractSized(image.height, image.width); }
  [[nodiscard]] FeatureMap<float> Extract(const ImageViewF& image) { return ExtractSized(image.height, image.width); }

  /// Reads one file: checks D and finiteness, sets the stride, normalises if asked.
  [[nodiscard]] FeatureMap<float> Load(const std::filesystem::path& file) {
    DINEMO_CHECK(std::filesystem::exists(file), "NpyFeatures: ", file.string(), " does not exist");
    FeatureMap<float> fm = loader_(file, options_.channels_first);
    const std::string source = file.string();
    DINEMO_CHECK(fm.dim() > 0, source, ": empty feature map");
    if (dim_ == 0) dim_ = fm.dim();
    DINEMO_CHECK(fm.dim() == dim_, source, ": features have D = ", fm.dim(), ", expected ", dim_,
                 options_.channels_first ? "" : " (a (D, H, W) file needs channels_first)");
    fm.Check(source);
    fm.set_stride(options_.stride);
    if (options_.normalize) fm.Normalize();
    return fm;
  }

 private:
  FeatureMap<float> ExtractSized(int height, int width) {
    DINEMO_CHECK(selected_.has_value(),
                 "NpyFeatures::Extract: no file selected (call Select(image_id) first)");
    const std::filesystem::path file = *selected_;
    selected_.reset();
    FeatureMap<float> fm = Load(file);
    if (options_.size_tolerance >= 0) {
      const int eh = height / options_.stride, ew = width / options_.stride;
      DINEMO_CHECK(std::abs(fm.height() - eh) <= options_.size_tolerance &&
                       std::abs(fm.width() - ew) <= options_.size_tolerance,
                   file.string(), ": feature map ", fm.height(), "x", fm.width(),
                   " does not fit a ", height, "x", width, " image at stride ", options_.stride,
                   " (expected about ", eh, "x", ew, ")");
    }
    return fm;
  }

  std::filesystem::path dir_;
  Options options_;
  Loader loader_;
  int dim_ = 0;
  std::optional<std::filesystem::path> selected_;
};

}  // namespace dinemo
