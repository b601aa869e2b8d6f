#include <catch2/catch.hpp>

#include <random>

#include "dinemo/io/image_io.hpp"
#include "io_test_support.hpp"

using namespace dinemo::io;

namespace {
Image Gradient(int w, int h, int c) {
  Image img{w, h, c, {}};
  img.pixels.resize(static_cast<std::size_t>(w) * h * c);
  for (int r = 0; r < h; ++r)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < c; ++k)
        img.pixels[(static_cast<std::size_t>(r) * w + x) * c + k] = static_cast<std::uint8_t>((r * 7 + x * 3 + k * 50) % 256);
  return img;
}
}  // namespace

TEST_CASE("PNG round trip is lossless for 1-4 channels", "[io][image]") {
  const auto dir = dinemo::test::ScratchDir("png_rt");
  for (int c = 1; c <= 4; ++c) {
    const Image img = Gradient(37, 19, c);
    const auto p = dir / dinemo::test::Cat("g", std::to_string(c), ".png");
    WritePng(p, img);
    const Image back = ReadImage(p);
    CHECK(back.width == 37);
    CHECK(back.height == 19);
    CHECK(back.channels == c);
    CHECK(back.pixels == img.pixels);
  }
  // Channel conversion on read: grey -> RGB replicates the value.
  const Image rgb = ReadImage(dir / "g1.png", 3);
  CHECK(rgb.channels == 3);
  CHECK(rgb.pixels[3 * 5 + 2] == Gradient(37, 19, 1).pixels[5]);
  CHECK(rgb.View().width == 37);
  CHECK_THROWS_AS(ReadImage(dir / "g1.png").View(), dinemo::Error);
}

TEST_CASE("JPEG round trip stays close and reads the shared car photo", "[io][image]") {
  const auto dir = dinemo::test::ScratchDir("jpeg_rt");
  const Image img = Gradient(64, 48, 3);
  WriteJpeg(dir / "g.jpg", img, 95);
  const Image back = ReadImage(dir / "g.jpg");
  REQUIRE(back.pixels.size() == img.pixels.size());
  double err = 0;
  for (std::size_t i = 0; i < img.pixels.size(); ++i) err += std::abs(int(back.pixels[i]) - int(img.pixels[i]));
  CHECK(err / static_cast<double>(img.pixels.size()) < 6.0);
  CHECK_THROWS_WITH(WriteJpeg(dir / "q.jpg", img, 0), Catch::Contains("quality"));
  if (dinemo::test::HaveData("pascal3d-sample/car_image.JPEG")) {
    const Image car = ReadImage(dinemo::test::DataDir() / "pascal3d-sample/car_image.JPEG");
    CHECK(car.width == 672);  // NeMo car crop, SOURCE.txt
    CHECK(car.height == 256);
    CHECK(car.channels == 3);
  }
}

TEST_CASE("Image errors name the file", "[io][image]") {
  const auto dir = dinemo::test::ScratchDir("img_err");
  dinemo::test::WriteText(dir / "not.png", "this is not an image");
  CHECK_THROWS_WITH(ReadImage(dir / "not.png"), Catch::Contains("not.png"));
  Image bad{4, 4, 3, std::vector<std::uint8_t>(5)};
  CHECK_THROWS_WITH(WritePng(dir / "bad.png", bad), Catch::Contains("bad.png"));
  CHECK_FALSE(std::filesystem::exists(dir / "bad.png"));
}

TEST_CASE("ResizeImage keeps constants, keeps a linear ramp's mean, and checks sizes", "[io][image]") {
  Image flat{13, 7, 3, std::vector<std::uint8_t>(13 * 7 * 3, 0)};
  for (std::size_t i = 0; i < flat.pixels.size(); ++i) flat.pixels[i] = static_cast<std::uint8_t>(40 + 60 * (i % 3));
  for (auto [w, h] : {std::pair{26, 14}, {5, 3}, {13, 7}}) {
    const Image r = ResizeImage(flat, w, h);
    REQUIRE(r.width == w);
    REQUIRE(r.height == h);
    REQUIRE(r.channels == 3);
    for (std::size_t i = 0; i < r.pixels.size(); ++i) CHECK(static_cast<int>(r.pixels[i]) == 40 + 60 * static_cast<int>(i % 3));
  }
  // A horizontal ramp 0..250 over 26 columns, halved: columns stay ordered, the mean is kept.
  Image ramp{26, 4, 1, std::vector<std::uint8_t>(26 * 4)};
  for (int r = 0; r < 4; ++r)
    for (int c = 0; c < 26; ++c) ramp.pixels[static_cast<std::size_t>(r) * 26 + c] = static_cast<std::uint8_t>(10 * c);
  const Image half = ResizeImage(ramp, 13, 2);
  double mean = 0;
  for (int c = 0; c < 13; ++c) {
    mean += half.pixels[static_cast<std::size_t>(c)];
    if (c > 0) CHECK(half.pixels[static_cast<std::size_t>(c)] > half.pixels[static_cast<std::size_t>(c - 1)]);
  }
  CHECK(mean / 13 == Approx(125.0).margin(3.0));
  CHECK_THROWS_WITH(ResizeImage(flat, 0, 4), Catch::Contains("target size"));
  Image bad{4, 4, 3, std::vector<std::uint8_t>(5)};
  CHECK_THROWS_AS(ResizeImage(bad, 2, 2), dinemo::Error);
}

TEST_CASE("A PNG chunk longer than the file is refused before stb allocates it", "[io][image][fuzz]") {
  // Found by tests/fuzz (image): an IDAT declaring more than a gigabyte in a file of a few bytes
  // was allocated in full by stb_image before its read failed.
  const std::filesystem::path path =
      dinemo::test::SourceDir() / "tests/fuzz/corpus/image/finding-png-chunk-length.png";
  CHECK_THROWS_WITH(ReadImage(path), Catch::Contains("finding-png-chunk-length.png") &&
                                         Catch::Contains("truncated PNG") && Catch::Contains("'IDAT'"));
  // A PNG whose chunks all fit still decodes.
  const auto dir = dinemo::test::ScratchDir("png_chunks");
  WritePng(dir / "ok.png", Gradient(5, 3, 3));
  CHECK(ReadImage(dir / "ok.png").width == 5);
}

TEST_CASE("A JPEG behind FF fill bytes gets the Huffman table check too", "[io][image][fuzz]") {
  // Found by tests/fuzz (image): stb_image skips FF fill bytes before the SOI marker, the table
  // check did not, and a DHT declaring more than 256 codes reached stb's 257-entry size list.
  const std::filesystem::path path = dinemo::test::SourceDir() / "tests/fuzz/corpus/image/finding-jpeg-fill-bytes.jpg";
  CHECK_THROWS_WITH(ReadImage(path), Catch::Contains("finding-jpeg-fill-bytes.jpg") && Catch::Contains("Huffman"));
}

TEST_CASE("Only PNG and JPEG are decoded: signature-less TGA bytes are refused", "[io][image][fuzz]") {
  // Found by tests/fuzz (image): TGA has no signature, so 47 arbitrary bytes decoded as a TGA of
  // tens of millions of pixels (a 2 s timeout under the sanitizers).
  const std::filesystem::path path = dinemo::test::SourceDir() / "tests/fuzz/corpus/image/finding-tga-any-bytes.tga";
  CHECK_THROWS_WITH(ReadImage(path), Catch::Contains("finding-tga-any-bytes.tga") &&
                                         Catch::Contains("not a decodable image"));
}

TEST_CASE("A PNG whose first IDAT is empty is refused before stb copies into no buffer", "[io][image][fuzz]") {
  // Found by tests/fuzz (image): stb_image passed a null buffer to memcpy for an empty first IDAT.
  const std::filesystem::path path = dinemo::test::SourceDir() / "tests/fuzz/corpus/image/finding-png-empty-idat.png";
  CHECK_THROWS_WITH(ReadImage(path), Catch::Contains("finding-png-empty-idat.png") &&
                                         Catch::Contains("chunk 'IDAT' at byte 33 is empty"));
}

TEST_CASE("A JPEG declaring more pixels than its bytes can code is refused before decoding", "[io][image][fuzz]") {
  // Found by tests/fuzz (image): 820 bytes declaring 63756 × 564 pixels, which stb_image decodes
  // from padding (a 2 s timeout under the sanitizers). Each 8×8 block takes at least one bit.
  const std::filesystem::path path = dinemo::test::SourceDir() / "tests/fuzz/corpus/image/finding-jpeg-truncated-large.jpg";
  CHECK_THROWS_WITH(ReadImage(path), Catch::Contains("finding-jpeg-truncated-large.jpg") &&
                                         Catch::Contains("63756x564 pixels cannot be coded in its 820 bytes"));
  // Real JPEGs are far below the bound: a uniform 2048 × 1024 image (the most compressible kind).
  const auto dir = dinemo::test::ScratchDir("jpeg_density");
  Image flat;
  flat.width = 2048;
  flat.height = 1024;
  flat.channels = 3;
  flat.pixels.assign(static_cast<std::size_t>(2048) * 1024 * 3, 128);
  WriteJpeg(dir / "flat.jpg", flat, 50);
  const Image back = ReadImage(dir / "flat.jpg");
  CHECK(back.width == 2048);
  CHECK(back.height == 1024);
}
