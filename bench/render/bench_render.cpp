// dinemo rasteriser vs Mesa llvmpipe (OSMesa): same mesh, image size and pose; face-id pass
// including read-back. dinemo runs at 1 and 2 threads (/threads:N); llvmpipe uses the thread
// count of the LP_NUM_THREADS environment variable (read once per process), reported as the
// lp_threads counter. Run once per LP_NUM_THREADS value, e.g.
//   LP_NUM_THREADS=1 bench_render; LP_NUM_THREADS=2 bench_render
#include <benchmark/benchmark.h>

#include <cstdlib>
#include <filesystem>
#include <memory>
#include <numbers>
#include <random>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/core/viewpoint.hpp"
#include "dinemo/render/interpolate.hpp"
#include "dinemo/render/rasterizer.hpp"
#include "render_test_util.hpp"
#if DINEMO_BENCH_WITH_MESA
#include "mesa_rasterizer.hpp"
#endif
#if DINEMO_BENCH_WITH_IO
#include "dinemo/io/mesh_io.hpp"
#endif

namespace {

using dinemo::PinholeCamerad;
using dinemo::Rigid3d;
using dinemo::TriangleMesh;

struct Case {
  const TriangleMesh<double>* mesh;
  PinholeCamerad cam;
  Rigid3d pose;
};

const TriangleMesh<double>& Cuboid() {
  static const auto m = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 1000);
  return m;
}

const TriangleMesh<double>* CarOff() {
#if DINEMO_BENCH_WITH_IO
  static const std::unique_ptr<TriangleMesh<double>> m = []() -> std::unique_ptr<TriangleMesh<double>> {
    const auto p = std::filesystem::path(DINEMO_DATA_DIR) / "pascal3d-sample/car.off";
    if (!std::filesystem::exists(p)) return nullptr;
    return std::make_unique<TriangleMesh<double>>(dinemo::io::ReadOff(p));
  }();
  return m.get();
#else
  return nullptr;
#endif
}

Rigid3d Pose(double distance) {
  dinemo::Pascal3DViewpointd vp;
  vp.azimuth = 0.7;
  vp.elevation = 0.3;
  vp.theta = 0.05;
  vp.distance = distance;
  return dinemo::ViewpointToPose(vp);
}

// 0: cuboid 32×84, 1: cuboid 256×672, 2: car.off 512², 3: car.off 1024².
bool MakeCase(int which, Case& c) {
  switch (which) {
    case 0: c = {&Cuboid(), {375.0, 375.0, 42.0, 16.0, 84, 32}, Pose(5.0)}; return true;
    case 1: c = {&Cuboid(), {3000.0, 3000.0, 336.0, 128.0, 672, 256}, Pose(5.0)}; return true;
    case 2: c = {CarOff(), {1500.0, 1500.0, 256.0, 256.0, 512, 512}, Pose(3.0)}; return c.mesh != nullptr;
    case 3: c = {CarOff(), {3000.0, 3000.0, 512.0, 512.0, 1024, 1024}, Pose(3.0)}; return c.mesh != nullptr;
    default: return false;
  }
}

const char* kCaseNames[] = {"cuboid_32x84", "cuboid_256x672", "car_off_512x512", "car_off_1024x1024"};

void BM_Dinemo(benchmark::State& state) {
  Case c;
  if (!MakeCase(static_cast<int>(state.range(0)), c)) {
    state.SkipWithError("car.off not available (needs dinemo::io and DINEMO_DATA_DIR)");
    return;
  }
  dinemo::RasterOptions opt;
  opt.num_threads = static_cast<int>(state.range(1));
  opt.barycentrics = state.range(2) != 0;
  dinemo::RasterBuffers out;
  dinemo::Rasterize(*c.mesh, c.pose, c.cam, opt, out);  // warm-up: first touch of the buffers
  for (auto _ : state) {
    dinemo::Rasterize(*c.mesh, c.pose, c.cam, opt, out);
    benchmark::DoNotOptimize(out.face_id.data());
  }
  state.SetLabel(kCaseNames[state.range(0)]);
}
// bary:1 resolves face id, depth and barycentrics; bary:0 face id and depth only (the work the
// llvmpipe pass does).
BENCHMARK(BM_Dinemo)->ArgsProduct({{0, 1, 2, 3}, {1, 2}, {1, 0}})->ArgNames({"case", "threads", "bary"})->Unit(benchmark::kMicrosecond)->UseRealTime()->MeasureProcessCPUTime();

#if DINEMO_BENCH_WITH_MESA
dinemo::test::MesaRasterizer& Mesa() {
  static dinemo::test::MesaRasterizer m;
  return m;
}

void BM_Mesa(benchmark::State& state) {
  Case c;
  if (!MakeCase(static_cast<int>(state.range(0)), c)) {
    state.SkipWithError("car.off not available (needs dinemo::io and DINEMO_DATA_DIR)");
    return;
  }
  auto& mesa = Mesa();
  mesa.SetMesh(*c.mesh);
  std::vector<std::int32_t> ids;
  mesa.Render(c.pose, c.cam, 0.5, 20.0, ids, nullptr);  // warm-up (renderbuffer allocation)
  for (auto _ : state) {
    mesa.Render(c.pose, c.cam, 0.5, 20.0, ids, nullptr);
    benchmark::DoNotOptimize(ids.data());
  }
  const char* env = std::getenv("LP_NUM_THREADS");
  state.counters["lp_threads"] = env ? std::atof(env) : -1;
  state.SetLabel(kCaseNames[state.range(0)]);
}
BENCHMARK(BM_Mesa)->DenseRange(0, 3)->ArgName("case")->Unit(benchmark::kMicrosecond)->UseRealTime()->MeasureProcessCPUTime();
#endif

// NeMo's initialisation sweep: 144 poses (12 azimuths × 4 elevations × 3 thetas, distance 5) of
// the car template at 32×84.
std::vector<Rigid3d> SweepPoses() {
  std::vector<Rigid3d> poses;
  constexpr double deg = std::numbers::pi / 180.0;
  for (int a = 0; a < 12; ++a)
    for (double e : {-30.0, 0.0, 30.0, 60.0})
      for (double t : {-30.0, 0.0, 30.0}) {
        dinemo::Pascal3DViewpointd vp;
        vp.azimuth = 2 * std::numbers::pi * a / 12;
        vp.elevation = e * deg;
        vp.theta = t * deg;
        vp.distance = 5.0;
        poses.push_back(dinemo::ViewpointToPose(vp));
      }
  return poses;
}

void BM_Dinemo_Sweep144(benchmark::State& state) {
  const auto poses = SweepPoses();
  const PinholeCamerad cam{375.0, 375.0, 42.0, 16.0, 84, 32};
  dinemo::RasterOptions opt;
  opt.num_threads = static_cast<int>(state.range(0));
  dinemo::RasterBuffers out;
  dinemo::Rasterize(Cuboid(), poses[0], cam, opt, out);
  for (auto _ : state) {
    for (const auto& p : poses) {
      dinemo::Rasterize(Cuboid(), p, cam, opt, out);
      benchmark::DoNotOptimize(out.face_id.data());
    }
  }
}
BENCHMARK(BM_Dinemo_Sweep144)->Arg(1)->Arg(2)->ArgName("threads")->Unit(benchmark::kMicrosecond)->UseRealTime()->MeasureProcessCPUTime();

#if DINEMO_BENCH_WITH_MESA
void BM_Mesa_Sweep144(benchmark::State& state) {
  const auto poses = SweepPoses();
  const PinholeCamerad cam{375.0, 375.0, 42.0, 16.0, 84, 32};
  auto& mesa = Mesa();
  mesa.SetMesh(Cuboid());
  std::vector<std::int32_t> ids;
  mesa.Render(poses[0], cam, 0.5, 20.0, ids, nullptr);
  for (auto _ : state) {
    for (const auto& p : poses) {
      mesa.Render(p, cam, 0.5, 20.0, ids, nullptr);
      benchmark::DoNotOptimize(ids.data());
    }
  }
}
BENCHMARK(BM_Mesa_Sweep144)->Unit(benchmark::kMicrosecond)->UseRealTime()->MeasureProcessCPUTime();
#endif

// Feature interpolation, D = 128 float features, cuboid raster at 32×84 and 256×672.
void BM_Interpolate128(benchmark::State& state) {
  Case c;
  MakeCase(static_cast<int>(state.range(0)), c);
  dinemo::RasterBuffers raster;
  dinemo::Rasterize(*c.mesh, c.pose, c.cam, {}, raster);
  const dinemo::RowMajorMatrixX<float> features =
      dinemo::RowMajorMatrixX<float>::Random(c.mesh->NumVertices(), 128);
  dinemo::RowMajorMatrixX<float> out(static_cast<Eigen::Index>(raster.NumPixels()), 128);
  dinemo::Interpolate(raster, c.mesh->faces, features, out, 1);  // first touch of the 128-d map
  for (auto _ : state) {
    dinemo::Interpolate(raster, c.mesh->faces, features, out, static_cast<int>(state.range(1)));
    benchmark::DoNotOptimize(out.data());
  }
  state.SetLabel(kCaseNames[state.range(0)]);
}
BENCHMARK(BM_Interpolate128)->ArgsProduct({{0, 1}, {1, 2}})->ArgNames({"case", "threads"})->Unit(benchmark::kMicrosecond)->UseRealTime()->MeasureProcessCPUTime();

}  // namespace

BENCHMARK_MAIN();
