// InputLimits: the readers take the limits in force when they start, by name from the CLI.
#include <catch2/catch.hpp>

#include <string>

#include "dinemo/io/image_io.hpp"
#include "dinemo/io/limits.hpp"
#include "dinemo/io/predictions_io.hpp"
#include "io_test_support.hpp"

namespace {
// Restores the limits a test changed, whatever it throws.
struct RestoreLimits {
  dinemo::io::InputLimits saved = dinemo::io::CurrentInputLimits();
  ~RestoreLimits() { dinemo::io::SetInputLimits(saved); }
};
}  // namespace

TEST_CASE("the input limits are the documented defaults, checked and named", "[io][limits]") {
  const dinemo::io::InputLimits d;
  CHECK(d.image_pixels == (std::uint64_t{1} << 26));
  CHECK(d.jsonl_line_bytes == (std::uint64_t{1} << 20));
  CHECK(d.gltf_node_instances == (std::uint64_t{1} << 20));
  CHECK(dinemo::io::InputLimitFields().size() == 8);
  dinemo::io::InputLimits zero;
  zero.gltf_vertices = 0;
  CHECK_THROWS_WITH(zero.Check(), Catch::Contains("InputLimits.gltf_vertices must be in [1, 2^62], got 0"));
  CHECK_THROWS_WITH(dinemo::io::SetInputLimit("pixels", 5), Catch::Contains("unknown limit 'pixels'") &&
                                                               Catch::Contains("image_pixels, gltf_bytes"));
}

TEST_CASE("a changed limit holds for the reads that follow", "[io][limits]") {
  const RestoreLimits restore;
  const auto dir = dinemo::test::ScratchDir("limits");
  dinemo::io::WritePng(dir / "a.png", dinemo::io::Image{20, 10, 1, std::vector<std::uint8_t>(200, 7)});
  dinemo::io::SetInputLimit("image_pixels", 199);
  CHECK_THROWS_WITH(dinemo::io::ReadImage(dir / "a.png"), Catch::Contains("the limit image_pixels is 199"));
  dinemo::io::SetInputLimit("image_pixels", 200);
  CHECK(dinemo::io::ReadImage(dir / "a.png").pixels.size() == 200);
  // A PNG header declaring 100000² pixels (stb_image calls it "unknown image type") is named by
  // its size and the limit.
  std::string png = dinemo::test::ReadAll(dir / "a.png");
  for (const int at : {16, 20}) png.replace(static_cast<std::size_t>(at), 4, std::string("\0\x01\x86\xa0", 4));
  dinemo::test::WriteText(dir / "huge.png", png);
  CHECK_THROWS_WITH(dinemo::io::ReadImage(dir / "huge.png"),
                    Catch::Contains("image size 100000x100000 is out of range (the limit image_pixels is 200)"));

  const std::string line = R"({"id": "0000", "azimuth_deg": 10, "elevation_deg": 5, "theta_deg": 0, "pad": ")" +
                           std::string(300, 'x') + "\"}\n";
  dinemo::test::WriteText(dir / "p.jsonl", line);
  dinemo::io::SetInputLimit("jsonl_line_bytes", 100);
  CHECK_THROWS_WITH(dinemo::io::ReadPredictions(dir / "p.jsonl"), Catch::Contains("line 1: longer than the limit jsonl_line_bytes = 100 bytes"));
  dinemo::io::SetInputLimits(dinemo::io::InputLimits{});
  CHECK(dinemo::io::ReadPredictions(dir / "p.jsonl").size() == 1);
}
