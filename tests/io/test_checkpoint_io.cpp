// Training checkpoints: what WriteTrainingCheckpoint writes, ReadTrainingCheckpoint reads back field
// by field (the mesh bit-exact); absent checkpoints are none; malformed state names file and field.
#include <catch2/catch.hpp>

#include <string>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/io/checkpoint_io.hpp"
#include "dinemo/train/zero_shot.hpp"
#include "io_test_support.hpp"

namespace fs = std::filesystem;

namespace checkpoint_io_test {

// Banks as training leaves them (rows of any length) on a small cuboid template.
struct TrainedBanks {
  dinemo::TriangleMesh<double> template_mesh = dinemo::BuildCuboidTemplate(dinemo::CarBox(), 30);
  dinemo::train::ContrastiveParameters<float> params;
  TrainedBanks() {
    params.vertex_bank = 3.0f * Eigen::MatrixXf::Random(template_mesh.NumVertices(), 4);
    params.background_bank = Eigen::MatrixXf::Random(5, 4);
  }
};

std::string CheckpointError(const std::function<void()>& f) {
  try {
    f();
  } catch (const dinemo::Error& e) {
    return e.what();
  }
  return "";
}

}  // namespace checkpoint_io_test

using namespace checkpoint_io_test;

TEST_CASE("NeuralMeshFromBanks: the template with the banks as unit rows", "[io][checkpoint][train]") {
  const TrainedBanks t;
  const auto nm = dinemo::train::NeuralMeshFromBanks(t.template_mesh, t.params, "car");
  CHECK(nm.category == "car");
  CHECK(nm.mesh.vertices == t.template_mesh.vertices.cast<float>());
  CHECK(nm.mesh.faces == t.template_mesh.faces);
  REQUIRE(nm.NumBackground() == 5);
  for (Eigen::Index i = 0; i < nm.NumVertices(); ++i) {
    const Eigen::RowVectorXf expected = t.params.vertex_bank.row(i).normalized();
    CHECK((nm.vertex_features.row(i) - expected).norm() < 1e-6f);
  }
  CHECK((nm.background_features.row(2) - t.params.background_bank.row(2).normalized()).norm() < 1e-6f);
  nm.Check();
}

TEST_CASE("Training checkpoint: written then read back field by field", "[io][checkpoint]") {
  const auto dir = dinemo::test::ScratchDir("checkpoint_round_trip");
  const TrainedBanks t;
  const auto nm = dinemo::train::NeuralMeshFromBanks(t.template_mesh, t.params, "car");
  const std::string loss = "step,epoch,loss,cross_entropy,clutter_similarity\n0,0,1.5,1.25,0.5\n1,0,1.25,1,0.5\n";
  dinemo::io::WriteTrainingCheckpoint(dir, nm, 3, 12, loss, {{"--labels", "raw"}, {"--seed", "7"}});

  const auto paths = dinemo::io::CheckpointPaths(dir);
  CHECK(paths.mesh == dir / "checkpoint.glb");
  CHECK(paths.state == dir / "checkpoint.json");
  CHECK(paths.loss == dir / "loss.csv");
  CHECK(dinemo::test::ReadAll(paths.state) ==
        "{\"epoch\":3,\"run\":{\"--labels\":\"raw\",\"--seed\":\"7\"},\"step\":12}\n");
  CHECK(dinemo::test::ReadAll(paths.loss) == loss);

  const auto c = dinemo::io::ReadTrainingCheckpoint(dir);
  REQUIRE(c);
  CHECK(c->epoch == 3);
  CHECK(c->step == 12);
  CHECK(c->run == std::map<std::string, std::string>{{"--labels", "raw"}, {"--seed", "7"}});
  REQUIRE(c->loss_csv);
  CHECK(*c->loss_csv == loss);
  CHECK(c->neural_mesh.category == nm.category);
  CHECK(c->neural_mesh.mesh.vertices == nm.mesh.vertices);
  CHECK(c->neural_mesh.mesh.faces == nm.mesh.faces);
  CHECK(c->neural_mesh.vertex_features == nm.vertex_features);
  CHECK(c->neural_mesh.background_features == nm.background_features);

  // A later epoch overwrites all three.
  const std::string longer = loss + "2,1,1,0.75,0.5\n";
  dinemo::io::WriteTrainingCheckpoint(dir, nm, 4, 16, longer);
  const auto later = dinemo::io::ReadTrainingCheckpoint(dir);
  REQUIRE(later);
  CHECK(later->epoch == 4);
  CHECK(later->step == 16);
  CHECK(later->loss_csv == longer);

  CHECK_THROWS_AS(dinemo::io::WriteTrainingCheckpoint(dir, nm, -1, 0, loss), dinemo::Error);
}

TEST_CASE("Training checkpoint: absent files give none, optional ones their defaults", "[io][checkpoint]") {
  const auto dir = dinemo::test::ScratchDir("checkpoint_absent");
  CHECK(!dinemo::io::ReadTrainingCheckpoint(dir));
  CHECK(!dinemo::io::ReadTrainingCheckpoint(dir / "missing"));
  const TrainedBanks t;
  dinemo::io::WriteTrainingCheckpoint(dir, dinemo::train::NeuralMeshFromBanks(t.template_mesh, t.params, "car"), 2,
                                      8, "step\n");
  const auto paths = dinemo::io::CheckpointPaths(dir);
  fs::remove(paths.loss);
  dinemo::test::WriteText(paths.state, "{\"epoch\": 2}");
  const auto c = dinemo::io::ReadTrainingCheckpoint(dir);
  REQUIRE(c);
  CHECK(c->epoch == 2);
  CHECK(c->step == 0);
  CHECK(!c->loss_csv);
  fs::remove(paths.mesh);
  CHECK(!dinemo::io::ReadTrainingCheckpoint(dir));
}

TEST_CASE("Training checkpoint: a malformed state names the file and the field", "[io][checkpoint]") {
  const auto dir = dinemo::test::ScratchDir("checkpoint_errors");
  const TrainedBanks t;
  dinemo::io::WriteTrainingCheckpoint(dir, dinemo::train::NeuralMeshFromBanks(t.template_mesh, t.params, "car"), 1,
                                      4, "step\n");
  const auto state = dinemo::io::CheckpointPaths(dir).state;
  const auto expect = [&](const std::string& text, const std::string& field) {
    dinemo::test::WriteText(state, text);
    const std::string msg = CheckpointError([&] { (void)dinemo::io::ReadTrainingCheckpoint(dir); });
    INFO(msg);
    CHECK(msg.find("checkpoint.json") != std::string::npos);
    CHECK(msg.find(field) != std::string::npos);
  };
  expect("{\"step\": 4}", "'epoch'");
  expect("{\"epoch\": -1, \"step\": 4}", "'epoch'");
  expect("{\"epoch\": 1.5, \"step\": 4}", "'epoch'");
  expect("{\"epoch\": \"1\", \"step\": 4}", "'epoch'");
  expect("{\"epoch\": 1, \"step\": null}", "'step'");
  expect("{\"epoch\": 1,", "not valid JSON");
  expect("[1, 4]", "JSON object");
  expect("{\"epoch\": 1, \"step\": 4, \"run\": [1]}", "'run'");
  expect("{\"epoch\": 1, \"step\": 4, \"run\": {\"--seed\": 7}}", "'run.--seed'");
}
