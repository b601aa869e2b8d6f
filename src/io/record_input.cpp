// One image's input at feature resolution: feature map, its camera, the mask at its size.
#include "dinemo/io/record_input.hpp"

#include <string>

#include "dinemo/core/error.hpp"
#include "dinemo/io/npy.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;

namespace {

/// A size mismatch between `file` and what describes it (`source`: "the camera", "record 'x'").
void CheckSize(const fs::path& file, const char* what, int width, int height, const PinholeCamerad& camera,
               std::string_view source) {
  if (camera.width == 0 && camera.height == 0) return;
  DINEMO_CHECK(width == camera.width && height == camera.height, file.string(), ": ", what, " is ", width, "x",
               height, " but ", source, " says ", camera.width, "x", camera.height, " (fields 'width', 'height')");
}

}  // namespace

FeatureInput LoadFeatureInput(const FeatureInputFiles& files, const PinholeCamerad& camera,
                              const FeatureInputOptions& options, std::string_view source) {
  options.Check();
  DINEMO_CHECK(files.features.empty() != files.image.empty(),
               "LoadFeatureInput: give a feature map or an image, exactly one (got '", files.features.string(),
               "' and '", files.image.string(), "')");
  DINEMO_CHECK(!options.require_image || !files.image.empty(), files.features.string(),
               ": features are read from a file, but this input must be an image");
  FeatureInput in;
  fs::path read;  // the file the features come from, for errors
  if (!files.image.empty()) {
    read = files.image;
    DINEMO_CHECK(static_cast<bool>(options.extract), files.image.string(),
                 ": an image input needs an extractor (FeatureInputOptions::extract)");
    Image img = ReadImage(files.image, 3);
    CheckSize(files.image, "image", img.width, img.height, camera, source);
    in.features = options.extract(img.View());
    DINEMO_CHECK(in.features.stride() > 0, files.image.string(), ": the extractor returned a map without a stride");
    PinholeCamerad image_camera = camera;
    image_camera.width = img.width;
    image_camera.height = img.height;
    in.feature_camera = image_camera.FeatureMap(in.features.stride());
    if (options.keep_image) in.image = std::move(img);
  } else {
    read = files.features;
    in.features = ReadFeatureMapNpy(files.features, options.channels_first);
    CheckSize(files.features, "feature map", in.features.width(), in.features.height(), camera, source);
    in.feature_camera = camera;
    in.feature_camera.width = in.features.width();
    in.feature_camera.height = in.features.height();
  }
  in.features.Check(read.string());
  if (options.use_mask && !files.mask.empty()) {
    const Image m = ReadImage(files.mask, 1);
    try {
      in.mask = options.mask_to_features(m.pixels, m.width, m.height, in.features.width(), in.features.height());
    } catch (const Error& e) {
      Fail(files.mask.string(), ": ", e.what());
    }
  }
  return in;
}

FeatureInput LoadRecordInput(const Dataset& dataset, const DatasetRecord& record, const FeatureInputOptions& options) {
  const std::string source = "record '" + record.id + "'";
  DINEMO_CHECK(!options.require_image || !record.image.empty(), (dataset.folder / "annotations.jsonl").string(),
               ": ", source, " has no field 'image' (this input needs images)");
  FeatureInputFiles files;
  // A record naming both is read from its features unless images are required.
  if (!record.features.empty() && !options.require_image) files.features = dataset.Resolve(record.features);
  else files.image = dataset.Resolve(record.image);
  if (options.use_mask && !record.mask.empty()) files.mask = dataset.Resolve(record.mask);
  return LoadFeatureInput(files, record.Camera(), options, source);
}

}  // namespace dinemo::io
