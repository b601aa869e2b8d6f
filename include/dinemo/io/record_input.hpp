#pragma once
/// \file
/// The input of one image at feature resolution: its feature map (read from a .npy, or extracted
/// from the image), the camera of that map and the object mask brought to the map's size. Every
/// command that reads a dataset record goes through LoadRecordInput, so a record gives the same
/// input whichever command reads it.
///
/// Files are checked against what describes them (the record, or the camera given with them):
/// sizes must agree, images are read as RGB and masks as grey; a mismatch raises dinemo::Error
/// naming the file and the field. io/ does not depend on features/, so the extractor and the mask
/// resampler come in through FeatureInputOptions (a FeatureExtractor's Extract and
/// features/mask.hpp's MaskToFeatureMap).

#include <cstdint>
#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string_view>
#include <vector>

#include "dinemo/core/camera.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/core/image.hpp"
#include "dinemo/eval/dataset.hpp"
#include "dinemo/io/image_io.hpp"

namespace dinemo::io {

/// Features of an RGB image; the map's stride() must be set (FeatureExtractor guarantees it).
using ImageFeatureFunction = std::function<FeatureMap<float>(const ImageViewU8& image)>;
/// A width×height mask (non-zero = object) at fw×fh feature pixels (1 = object): the signature
/// of MaskToFeatureMap.
using MaskResampleFunction = std::function<std::vector<std::uint8_t>(std::span<const std::uint8_t> mask, int width,
                                                                     int height, int fw, int fh)>;

struct FeatureInputOptions {
  ImageFeatureFunction extract;            ///< needed for inputs given as images
  MaskResampleFunction mask_to_features;   ///< needed when a mask is read
  bool use_mask = true;         ///< read the mask an input names (false: every input is unmasked)
  bool require_image = false;   ///< refuse inputs that have no image (features must come from pixels)
  bool keep_image = false;      ///< also return the RGB image of inputs given as images
  bool channels_first = false;  ///< a .npy holds (D, H, W) instead of (H, W, D)

  /// Throws when an image is required but no extractor is given, or masks are read without a
  /// resampler.
  void Check(std::string_view source = "FeatureInputOptions") const {
    DINEMO_CHECK(!require_image || static_cast<bool>(extract), source,
                 ": require_image needs an extractor ('extract')");
    DINEMO_CHECK(!use_mask || static_cast<bool>(mask_to_features), source,
                 ": use_mask needs a mask resampler ('mask_to_features')");
  }
};

/// The files of one input: a feature map or an image (exactly one), and optionally a mask (at the
/// feature map's size or at its image's).
struct FeatureInputFiles {
  std::filesystem::path features;  ///< .npy, (H, W, D) float
  std::filesystem::path image;     ///< PNG/JPEG
  std::filesystem::path mask;      ///< 8-bit PNG, non-zero = object; empty: none
};

struct FeatureInput {
  FeatureMap<float> features;
  PinholeCamerad feature_camera;                  ///< camera of `features`, in feature pixels
  std::optional<std::vector<std::uint8_t>> mask;  ///< H·W of the map, 1 = object; none: unmasked
  std::optional<Image> image;                     ///< the RGB image, when kept (keep_image)
};

/// Reads `files`. `camera` is in the pixels of the feature map, or of the image when the input is
/// an image (the result's camera is then mapped to the map's stride). A camera of zero width and
/// height takes the size of the file; any other size must match the file's. `source` names what
/// gave the camera in errors ("the camera", "record '0007'").
[[nodiscard]] FeatureInput LoadFeatureInput(const FeatureInputFiles& files, const PinholeCamerad& camera,
                                            const FeatureInputOptions& options,
                                            std::string_view source = "the camera");

/// The input of `record` of `dataset`: its features file when it names one, else its image; its
/// mask when it names one and options.use_mask; the camera from the record's fields.
[[nodiscard]] FeatureInput LoadRecordInput(const Dataset& dataset, const DatasetRecord& record,
                                           const FeatureInputOptions& options);

}  // namespace dinemo::io
