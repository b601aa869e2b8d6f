// LoadRecordInput / LoadFeatureInput: a record's features and mask come back as written, with the
// camera of the feature map; images go through the extractor; mismatches name the file and field.
#include <catch2/catch.hpp>

#include <string>
#include <vector>

#include "dinemo/features/mask.hpp"
#include "dinemo/io/dataset_io.hpp"
#include "dinemo/io/dataset_writer.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/npy.hpp"
#include "dinemo/io/record_input.hpp"
#include "io_test_support.hpp"

namespace fs = std::filesystem;

namespace record_input_test {

constexpr int kStride = 4;

// Stand-in extractor: one feature pixel per 4×4 cell, its top-left pixel's RGB / 255.
dinemo::FeatureMap<float> CellColours(const dinemo::ImageViewU8& im) {
  dinemo::FeatureMap<float> fm(im.height / kStride, im.width / kStride, 3, kStride);
  for (int r = 0; r < fm.height(); ++r)
    for (int c = 0; c < fm.width(); ++c)
      for (int k = 0; k < 3; ++k)
        fm.data()[(static_cast<std::size_t>(r) * fm.width() + c) * 3 + k] =
            static_cast<float>(im.At(r * kStride, c * kStride)[k]) / 255.0f;
  return fm;
}

dinemo::io::FeatureInputOptions CellOptions() {
  dinemo::io::FeatureInputOptions o;
  o.extract = &CellColours;
  o.mask_to_features = &dinemo::MaskToFeatureMap;
  return o;
}

dinemo::DatasetRecord SizedRecord(int width, int height) {
  dinemo::DatasetRecord r;
  r.viewpoint = {0.5, 0.2, 0.0, 5.0};
  r.fx = r.fy = 100.0;
  r.cx = 0.5 * width;
  r.cy = 0.5 * height;
  r.width = width;
  r.height = height;
  return r;
}

std::string InputError(const std::function<void()>& f) {
  try {
    f();
  } catch (const dinemo::Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace record_input_test

using namespace record_input_test;

TEST_CASE("LoadRecordInput: a feature record reads back its map, camera and mask", "[io][record_input]") {
  const auto dir = dinemo::test::ScratchDir("record_input_features");
  const int H = 3, W = 5, D = 2;
  dinemo::FeatureMap<float> fm(H, W, D);
  for (int i = 0; i < H * W * D; ++i) fm.data()[i] = 0.25f * static_cast<float>(i) - 3.0f;
  std::vector<std::uint8_t> mask(H * W, 0);
  mask[1] = mask[7] = mask[14] = 255;
  const dinemo::io::DatasetWriter writer(dir);
  std::vector<dinemo::DatasetRecord> records{SizedRecord(W, H)};
  records[0].id = "a";
  writer.WriteFeatureRecord("a", fm, mask, records[0]);
  writer.WriteAnnotations(records);
  const auto ds = dinemo::io::ReadDataset(dir);
  REQUIRE(ds.records.size() == 1);

  const auto in = dinemo::io::LoadRecordInput(ds, ds.records[0], CellOptions());
  REQUIRE(in.features.height() == H);
  REQUIRE(in.features.width() == W);
  REQUIRE(in.features.dim() == D);
  CHECK(std::equal(fm.values().begin(), fm.values().end(), in.features.values().begin()));
  CHECK(in.feature_camera.fx == 100.0);
  CHECK(in.feature_camera.fy == 100.0);
  CHECK(in.feature_camera.cx == 2.5);
  CHECK(in.feature_camera.cy == 1.5);
  CHECK(in.feature_camera.width == W);
  CHECK(in.feature_camera.height == H);
  REQUIRE(in.mask);
  std::vector<std::uint8_t> expected(H * W, 0);
  expected[1] = expected[7] = expected[14] = 1;
  CHECK(*in.mask == expected);
  CHECK(!in.image);

  auto no_mask = CellOptions();
  no_mask.use_mask = false;
  CHECK(!dinemo::io::LoadRecordInput(ds, ds.records[0], no_mask).mask);
}

TEST_CASE("LoadRecordInput: an image record is extracted, its camera mapped to the stride", "[io][record_input]") {
  const auto dir = dinemo::test::ScratchDir("record_input_image");
  const int H = 8, W = 12;
  std::vector<std::uint8_t> rgb(static_cast<std::size_t>(H) * W * 3);
  for (std::size_t i = 0; i < rgb.size(); ++i) rgb[i] = static_cast<std::uint8_t>((37 * i) % 251);
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(H) * W, 0);
  for (int r = 0; r < 4; ++r)
    for (int c = 4; c < 8; ++c) mask[static_cast<std::size_t>(r) * W + c] = 255;  // cell (0, 1)
  mask[static_cast<std::size_t>(5) * W + 1] = 255;                                  // 1 of 16 in cell (1, 0)
  const dinemo::io::DatasetWriter writer(dir);
  std::vector<dinemo::DatasetRecord> records{SizedRecord(W, H)};
  records[0].id = "b";
  writer.WriteImageRecord("b", W, H, rgb, mask, records[0]);
  writer.WriteAnnotations(records);
  const auto ds = dinemo::io::ReadDataset(dir);

  auto o = CellOptions();
  o.keep_image = true;
  const auto in = dinemo::io::LoadRecordInput(ds, ds.records[0], o);
  const auto direct = CellColours(dinemo::ImageViewU8{rgb, H, W});
  REQUIRE(in.features.height() == 2);
  REQUIRE(in.features.width() == 3);
  CHECK(std::equal(direct.values().begin(), direct.values().end(), in.features.values().begin()));
  const auto cam = ds.records[0].Camera().FeatureMap(kStride);
  CHECK(in.feature_camera.fx == cam.fx);
  CHECK(in.feature_camera.cx == cam.cx);
  CHECK(in.feature_camera.cy == cam.cy);
  CHECK(in.feature_camera.width == 3);
  CHECK(in.feature_camera.height == 2);
  REQUIRE(in.mask);
  CHECK(*in.mask == std::vector<std::uint8_t>{0, 1, 0, 0, 0, 0});
  REQUIRE(in.image);
  CHECK(in.image->channels == 3);
  CHECK(in.image->pixels == rgb);
}

TEST_CASE("LoadFeatureInput: a camera without a size takes the file's", "[io][record_input]") {
  const auto dir = dinemo::test::ScratchDir("record_input_camera");
  dinemo::FeatureMap<float> fm(4, 6, 3);
  for (int i = 0; i < 4 * 6 * 3; ++i) fm.data()[i] = static_cast<float>(i % 5);
  dinemo::io::WriteFeatureMapNpy(dir / "f.npy", fm);
  auto o = CellOptions();
  o.use_mask = false;
  const auto in = dinemo::io::LoadFeatureInput({dir / "f.npy", {}, {}}, {50.0, 60.0, 3.0, 2.0, 0, 0}, o);
  CHECK(in.feature_camera.fx == 50.0);
  CHECK(in.feature_camera.fy == 60.0);
  CHECK(in.feature_camera.width == 6);
  CHECK(in.feature_camera.height == 4);
  const std::string msg =
      InputError([&] { (void)dinemo::io::LoadFeatureInput({dir / "f.npy", {}, {}}, {50.0, 60.0, 3.0, 2.0, 7, 4}, o); });
  INFO(msg);
  CHECK(msg.find("f.npy") != std::string::npos);
  CHECK(msg.find("the camera says 7x4") != std::string::npos);
}

TEST_CASE("LoadRecordInput: errors name the file and the field", "[io][record_input]") {
  const auto dir = dinemo::test::ScratchDir("record_input_errors");
  const dinemo::io::DatasetWriter writer(dir);
  std::vector<std::uint8_t> rgb(8 * 12 * 3, 100);
  // The record says 12x8; the image it names is 12x8, the second record claims 16x8 for it.
  std::vector<dinemo::DatasetRecord> records{SizedRecord(12, 8), SizedRecord(16, 8)};
  records[0].id = "ok";
  writer.WriteImageRecord("ok", 12, 8, rgb, {}, records[0]);
  records[1].id = "wide";
  records[1].image = records[0].image;
  writer.WriteAnnotations(records);
  const auto ds = dinemo::io::ReadDataset(dir);

  const std::string size = InputError([&] { (void)dinemo::io::LoadRecordInput(ds, ds.records[1], CellOptions()); });
  INFO(size);
  CHECK(size.find("images/ok.png") != std::string::npos);
  CHECK(size.find("record 'wide'") != std::string::npos);
  CHECK(size.find("'width'") != std::string::npos);

  // A features-only record where images are required.
  auto features_record = SizedRecord(3, 2);
  features_record.id = "f";
  features_record.features = "features/f.npy";
  auto o = CellOptions();
  o.require_image = true;
  const std::string image = InputError([&] { (void)dinemo::io::LoadRecordInput(ds, features_record, o); });
  INFO(image);
  CHECK(image.find("annotations.jsonl") != std::string::npos);
  CHECK(image.find("record 'f'") != std::string::npos);
  CHECK(image.find("'image'") != std::string::npos);

  // A mask of neither the image's nor the map's size names the mask file.
  dinemo::io::WritePng(dir / "bad_mask.png", dinemo::io::MaskImage(std::vector<std::uint8_t>(5 * 5, 255), 5, 5));
  auto masked = ds.records[0];
  masked.mask = "bad_mask.png";
  const std::string mask = InputError([&] { (void)dinemo::io::LoadRecordInput(ds, masked, CellOptions()); });
  INFO(mask);
  CHECK(mask.find("bad_mask.png") != std::string::npos);

  // Options: an image input needs an extractor, a mask a resampler.
  dinemo::io::FeatureInputOptions none;
  none.require_image = true;
  CHECK(InputError([&] { none.Check(); }).find("'extract'") != std::string::npos);
  none.require_image = false;
  CHECK(InputError([&] { none.Check(); }).find("'mask_to_features'") != std::string::npos);
}
