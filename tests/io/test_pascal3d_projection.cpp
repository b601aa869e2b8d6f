// Real-reference check: the PASCAL3D+ car CAD model projected with its annotation through the core
// API must match an independent numpy implementation of the convention and the annotated box.
#include <catch2/catch.hpp>

#include <sstream>

#include "dinemo/core/viewpoint.hpp"
#include "dinemo/io/annotation_io.hpp"
#include "dinemo/io/mesh_io.hpp"
#include "io_test_support.hpp"

TEST_CASE("PASCAL3D+ sample: projected CAD box matches numpy and the annotation", "[io][pascal3d][data]") {
  if (!dinemo::test::HaveData("pascal3d-sample/car.off") ||
      !dinemo::test::HaveData("pascal3d-sample/car_annotation.json") || !dinemo::test::HavePython())
    return;
  const auto off = dinemo::test::DataDir() / "pascal3d-sample/car.off";
  const auto json = dinemo::test::DataDir() / "pascal3d-sample/car_annotation.json";
  const auto mesh = dinemo::io::ReadOff(off);
  const auto ann = dinemo::io::ReadNemoAnnotationJson(json);

  const auto T_cam_obj = dinemo::ViewpointToPose(ann.Viewpoint());
  const auto cam = dinemo::Pascal3DCamera(ann.focal, ann.viewport, ann.px, ann.py, ann.width, ann.height);
  Eigen::Vector2d lo = Eigen::Vector2d::Constant(1e300), hi = -lo;
  for (Eigen::Index i = 0; i < mesh.NumVertices(); ++i) {
    const Eigen::Vector3d p_cam = T_cam_obj * mesh.Vertex(i);
    REQUIRE(p_cam.z() > 0);  // in front of the camera
    const Eigen::Vector2d uv = cam.Project(p_cam);
    lo = lo.cwiseMin(uv);
    hi = hi.cwiseMax(uv);
  }

  const auto r = dinemo::test::RunPython("pascal3d_project.py", dinemo::test::Quote(off.string()) + " " +
                                                                    dinemo::test::Quote(json.string()));
  INFO(r.output);
  REQUIRE(r.status == 0);
  std::istringstream in(r.output);
  double ref[4];
  REQUIRE(in >> ref[0] >> ref[1] >> ref[2] >> ref[3]);
  const double got[4] = {lo.x(), lo.y(), hi.x(), hi.y()};
  for (int k = 0; k < 4; ++k) {
    INFO("box side " << k << ": dinemo " << got[k] << " numpy " << ref[k] << " annotated " << ann.bbox[k]);
    CHECK(std::abs(got[k] - ref[k]) < 1e-6);
    CHECK(std::abs(got[k] - ann.bbox[k]) < 20.0);
  }
}
