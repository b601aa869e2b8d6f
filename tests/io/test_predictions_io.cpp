// predictions.jsonl: every angle names its unit, and a bare one is refused.
#include <catch2/catch.hpp>

#include <cmath>
#include <numbers>

#include "dinemo/io/predictions_io.hpp"
#include "io_test_support.hpp"

using dinemo::io::ParsePrediction;

TEST_CASE("predictions round-trip in degrees and read radians when they say so", "[io][predictions]") {
  dinemo::io::PosePrediction p;
  p.id = "0007";
  p.viewpoint = {1.25, -0.5, 0.125, 5.5};
  p.score = -0.25;
  p.std_deg = {3.0, std::nan(""), 1.5};
  p.iterations = 17;
  p.time_ms = 4.5;
  const std::string line = dinemo::io::SerializePrediction(p);
  CHECK(line.find("\"azimuth_deg\"") != std::string::npos);
  CHECK(line.find("\"std_deg\":[3.0,null,1.5]") != std::string::npos);
  const auto q = ParsePrediction(line, "line 1");
  CHECK(q.id == "0007");
  CHECK(q.viewpoint.azimuth == Approx(1.25).epsilon(1e-15));
  CHECK(q.viewpoint.elevation == Approx(-0.5).epsilon(1e-15));
  CHECK(q.viewpoint.theta == Approx(0.125).epsilon(1e-15));
  CHECK(q.viewpoint.distance == 5.5);
  CHECK(q.std_deg[0] == 3.0);
  CHECK(std::isnan(q.std_deg[1]));
  CHECK(q.iterations == 17);
  // Radians are taken as such: 90 degrees either way.
  const auto r = ParsePrediction(R"({"id": "a", "azimuth_rad": 1.5707963267948966, "elevation_deg": 0, "theta_rad": 0})",
                                 "line 2");
  CHECK(r.viewpoint.azimuth == Approx(std::numbers::pi / 2));
  // A failed prediction: null angles.
  CHECK(std::isnan(ParsePrediction(R"({"id": "b", "azimuth_deg": null, "elevation_deg": null, "theta_deg": null})",
                                   "line 3")
                       .viewpoint.azimuth));
}

TEST_CASE("a prediction whose angle has no unit, or two, is refused by name", "[io][predictions]") {
  CHECK_THROWS_WITH(ParsePrediction(R"({"id": "a", "azimuth": 90, "elevation_deg": 0, "theta_deg": 0})", "p.jsonl:4"),
                    Catch::Contains("p.jsonl:4") && Catch::Contains("'azimuth' has no unit"));
  CHECK_THROWS_WITH(
      ParsePrediction(R"({"id": "a", "azimuth_deg": 90, "azimuth_rad": 1, "elevation_deg": 0, "theta_deg": 0})", "x"),
      Catch::Contains("both 'azimuth_deg' and 'azimuth_rad'"));
  CHECK_THROWS_WITH(ParsePrediction(R"({"id": "a", "azimuth_deg": 90, "theta_deg": 0})", "x"),
                    Catch::Contains("missing field 'elevation_deg'"));
  CHECK_THROWS_WITH(
      ParsePrediction(R"({"id": "a", "azimuth_deg": 9, "elevation_deg": 0, "theta_deg": 0, "std_deg": 3})", "x"),
      Catch::Contains("'std_deg' must be an array"));
}

TEST_CASE("ground truth from a folder: one annotation file per image id", "[io][predictions]") {
  const auto dir = dinemo::test::ScratchDir("gt_twins");
  const std::string ann = R"({"azimuth": 1.5, "elevation": 0.25, "theta": -0.5, "distance": 4, "principal": [10, 20]})";
  dinemo::test::WriteText(dir / "a.json", ann);
  dinemo::test::WriteText(dir / "b.json", ann);
  dinemo::test::WriteText(dir / "notes.txt", "not an annotation");
  const auto gt = dinemo::io::ReadGroundTruth(dir, 2);
  REQUIRE(gt.size() == 2);
  CHECK(gt[0].id == "a");
  CHECK(gt[1].level == 2);
  CHECK(gt[0].viewpoint.azimuth == 1.5);
  // a.json and its twin a.mat would both be image 'a' (counted twice before).
  dinemo::test::WriteText(dir / "a.mat", "MATLAB 5.0");
  CHECK_THROWS_WITH(dinemo::io::ReadGroundTruth(dir), Catch::Contains("a.mat") && Catch::Contains("'a'") &&
                                                          Catch::Contains("a.json"));
}
