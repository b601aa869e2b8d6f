// Real image check: car.off rasterised with car_annotation.json in the original 500×334 image has
// the silhouette box of the projected vertices (within 1 px); writes an overlay of the silhouette
// outline and of the cuboid template on the NeMo crop (car_image.JPEG). With DINEMO_DOC_IMAGES_DIR
// set, the overlay also goes there (docs/images/render_overlay.png in the repository).
#include <catch2/catch.hpp>

#include <cstdlib>
#include <limits>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/io/annotation_io.hpp"
#include "dinemo/io/image_io.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "test_support.hpp"

namespace {
// Pixels of the mask whose 4-neighbourhood leaves the mask.
std::vector<std::uint8_t> Outline(const dinemo::RasterBuffers& r) {
  std::vector<std::uint8_t> o(r.NumPixels(), 0);
  for (int y = 0; y < r.height; ++y)
    for (int x = 0; x < r.width; ++x) {
      const auto in = [&](int yy, int xx) {
        return yy >= 0 && xx >= 0 && yy < r.height && xx < r.width &&
               r.face_id[static_cast<std::size_t>(yy * r.width + xx)] >= 0;
      };
      if (in(y, x) && (!in(y - 1, x) || !in(y + 1, x) || !in(y, x - 1) || !in(y, x + 1)))
        o[static_cast<std::size_t>(y * r.width + x)] = 1;
    }
  return o;
}
}  // namespace

TEST_CASE("car.off with its annotation: silhouette box = projected-vertex box; crop overlay", "[render][real]") {
  if (!dinemo::test::HaveData("pascal3d-sample/car.off") ||
      !dinemo::test::HaveData("pascal3d-sample/car_annotation.json") ||
      !dinemo::test::HaveData("pascal3d-sample/car_image.JPEG"))
    return;
  const auto dir = dinemo::test::DataDir() / "pascal3d-sample";
  const auto mesh = dinemo::io::ReadOff(dir / "car.off");
  const auto ann = dinemo::io::ReadNemoAnnotationJson(dir / "car_annotation.json");
  REQUIRE(ann.width == 500);
  REQUIRE(ann.height == 334);
  const auto cam = ann.Camera(ann.width, ann.height);
  const auto pose = dinemo::ViewpointToPose(ann.Viewpoint());
  dinemo::RasterBuffers raster;
  dinemo::RasterOptions opt;
  opt.num_threads = 2;
  dinemo::Rasterize(mesh, pose, cam, opt, raster);
  double u0 = std::numeric_limits<double>::infinity(), v0 = u0, u1 = -u0, v1 = -u0;
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    const Eigen::Vector2d uv = cam.Project(Eigen::Vector3d(pose * mesh.Vertex(i)));
    u0 = std::min(u0, uv.x());
    v0 = std::min(v0, uv.y());
    u1 = std::max(u1, uv.x());
    v1 = std::max(v1, uv.y());
  }
  int c0 = raster.width, r0 = raster.height, c1 = -1, r1 = -1;
  for (int r = 0; r < raster.height; ++r)
    for (int c = 0; c < raster.width; ++c)
      if (raster.face_id[static_cast<std::size_t>(r * raster.width + c)] >= 0) {
        c0 = std::min(c0, c);
        r0 = std::min(r0, r);
        c1 = std::max(c1, c);
        r1 = std::max(r1, r);
      }
  // Pixel box [c0, c1 + 1) × [r0, r1 + 1) against the continuous vertex box.
  INFO("silhouette (" << c0 << "," << r0 << ")-(" << c1 + 1 << "," << r1 + 1 << ") vertices (" << u0
                      << "," << v0 << ")-(" << u1 << "," << v1 << ")");
  CHECK(std::abs(c0 - u0) <= 1.0);
  CHECK(std::abs(r0 - v0) <= 1.0);
  CHECK(std::abs(c1 + 1 - u1) <= 1.0);
  CHECK(std::abs(r1 + 1 - v1) <= 1.0);

  // Overlay on the NeMo crop: the car's outline (green) and the cuboid template's outline (red).
  auto image = dinemo::io::ReadImage(dir / "car_image.JPEG", 3);
  const auto window = dinemo::NemoCropWindow(cam, ann.distance, image.height, image.width);
  const auto crop_cam = window.Apply(cam);
  dinemo::Rasterize(mesh, pose, crop_cam, opt, raster);
  const auto car_outline = Outline(raster);
  std::size_t car_pixels = 0;
  for (auto id : raster.face_id) car_pixels += id >= 0;
  const auto cuboid = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  dinemo::Rasterize(cuboid, pose, crop_cam, opt, raster);
  const auto box_outline = Outline(raster);
  for (std::size_t p = 0; p < raster.NumPixels(); ++p) {
    std::uint8_t* px = &image.pixels[3 * p];
    if (box_outline[p]) px[0] = 255, px[1] = 40, px[2] = 40;
    if (car_outline[p]) px[0] = 40, px[1] = 255, px[2] = 40;
  }
  CHECK(car_pixels > static_cast<std::size_t>(image.width * image.height / 4));  // the car fills the crop
  dinemo::io::WritePng(dinemo::test::ScratchDir("render_overlay") / "render_overlay.png", image);
  if (const char* out = std::getenv("DINEMO_DOC_IMAGES_DIR"))
    dinemo::io::WritePng(std::filesystem::path(out) / "render_overlay.png", image);
}
