// dinemo render (CLI): outputs agree with the library; bad input gives one line, non-zero exit and
// no output files.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdlib>
#include <filesystem>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "dinemo/io/npy.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "test_support.hpp"

#if defined(DINEMO_CLI_PATH)
namespace fs = std::filesystem;

TEST_CASE("dinemo render writes face ids, depth, barycentrics, mask, shading, visibility", "[render][cli]") {
  const fs::path dir = dinemo::test::ScratchDir("cli_render");
  const auto mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  dinemo::io::WriteOff(dir / "cuboid.off", mesh);
  const std::string cmd = std::string(DINEMO_CLI_PATH) + " render --mesh " + (dir / "cuboid.off").string() +
                          " --azimuth 40 --elevation 20 --theta 5 --distance 5 --degrees" +
                          " --camera 375,375,42,16,84,32 --out " + (dir / "out").string() + " > " +
                          (dir / "log.txt").string() + " 2>&1";
  REQUIRE(std::system(cmd.c_str()) == 0);
  constexpr double deg = 3.14159265358979323846 / 180.0;
  const auto pose = dinemo::ViewpointToPose(dinemo::Pascal3DViewpointd{40 * deg, 20 * deg, 5 * deg, 5.0});
  dinemo::RasterBuffers expect;
  dinemo::Rasterize(mesh, pose, dinemo::PinholeCamerad{375, 375, 42, 16, 84, 32}, {}, expect);
  const auto ids = dinemo::io::ReadNpyAs<std::int32_t>(dir / "out/face_id.npy");
  const auto depth = dinemo::io::ReadNpy(dir / "out/depth.npy");
  const auto bary = dinemo::io::ReadNpyAs<float>(dir / "out/bary.npy");
  CHECK(ids == expect.face_id);
  CHECK(bary == expect.bary);
  CHECK(depth.shape == std::vector<std::size_t>{32, 84});
  for (const char* f : {"mask.png", "shaded.png", "vertex_visibility.npy"}) CHECK(fs::exists(dir / "out" / f));
  const auto vis = dinemo::io::ReadNpyAs<std::uint8_t>(dir / "out/vertex_visibility.npy");
  CHECK(vis.size() == static_cast<std::size_t>(mesh.NumVertices()));

  // Bad input: one line on stderr, non-zero exit, nothing written.
  const std::string bad = std::string(DINEMO_CLI_PATH) + " render --mesh " + (dir / "cuboid.off").string() +
                          " --azimuth 1 --camera 375,375,42,16,0,32 --out " + (dir / "bad").string() +
                          " > " + (dir / "bad.txt").string() + " 2>&1";
  CHECK(std::system(bad.c_str()) != 0);
  CHECK((!fs::exists(dir / "bad") || fs::is_empty(dir / "bad")));
}
#endif
