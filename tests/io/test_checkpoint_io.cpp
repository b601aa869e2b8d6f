// Training checkpoints: what WriteTrainingCheckpoint writes, ReadTrainingCheckpoint reads back field
// by field (the trainer's tensors bit-exact); absent checkpoints are none; malformed state names file
// and field. Training resumed from a checkpoint ends with the uninterrupted run's banks, bit for bit.
#include <catch2/catch.hpp>

#include <cstring>
#include <functional>
#include <limits>
#include <optional>
#include <random>
#include <string>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/io/checkpoint_io.hpp"
#include "dinemo/io/file_digest.hpp"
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

dinemo::io::TrainingCheckpoint Checkpoint(int epoch, int step, std::string loss) {
  dinemo::io::TrainingCheckpoint c;
  c.epoch = epoch;
  c.step = step;
  c.loss_csv = std::move(loss);
  return c;
}

void Write(const fs::path& dir, const TrainedBanks& t, const dinemo::io::TrainingCheckpoint& c) {
  dinemo::io::WriteTrainingCheckpoint(dir, dinemo::train::NeuralMeshFromBanks(t.template_mesh, t.params, "car"), c);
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
  auto written = Checkpoint(3, 2, loss);
  written.run = {{"--labels", "raw"}, {"--seed", "7"}};
  dinemo::io::WriteTrainingCheckpoint(dir, nm, written);

  const auto paths = dinemo::io::CheckpointPaths(dir);
  CHECK(paths.mesh == dir / "checkpoint.glb");
  CHECK(paths.state == dir / "checkpoint.json");
  CHECK(paths.loss == dir / "loss.csv");
  CHECK(dinemo::test::ReadAll(paths.state) ==
        "{\"epoch\":3,\"run\":{\"--labels\":\"raw\",\"--seed\":\"7\"},\"step\":2}\n");
  CHECK(dinemo::test::ReadAll(paths.loss) == loss);
  const auto mesh = dinemo::io::LoadNeuralMesh(paths.mesh);
  CHECK(mesh.vertex_features == nm.vertex_features);
  CHECK(mesh.background_features == nm.background_features);

  const auto c = dinemo::io::ReadTrainingCheckpoint(dir);
  REQUIRE(c);
  CHECK(c->epoch == 3);
  CHECK(c->step == 2);
  CHECK(c->threads == 0);
  CHECK(c->run == std::map<std::string, std::string>{{"--labels", "raw"}, {"--seed", "7"}});
  REQUIRE(c->loss_csv);
  CHECK(*c->loss_csv == loss);
  CHECK(c->tensors.empty());
  CHECK(c->counters.empty());

  // A later epoch overwrites all three; tensors (any values, empty ones included) and counters
  // come back bit-exact.
  const std::string longer = loss + "2,1,1,0.75,0.5\n";
  auto later = Checkpoint(4, 3, longer);
  later.threads = 2;
  dinemo::io::CheckpointTensor odd(3, 2);
  odd << -0.0f, 1e-45f, 3.4028235e38f, -1.17549435e-38f, 0.1f, -7.25f;
  later.tensors = {{"a", odd}, {"b", t.params.vertex_bank}, {"empty", dinemo::io::CheckpointTensor(0, 4)}};
  later.counters = {{"n", 7}, {"big", std::int64_t(1) << 62}};
  dinemo::io::WriteTrainingCheckpoint(dir, nm, later);
  const auto back = dinemo::io::ReadTrainingCheckpoint(dir);
  REQUIRE(back);
  CHECK(back->epoch == 4);
  CHECK(back->step == 3);
  CHECK(back->threads == 2);
  CHECK(back->loss_csv == longer);
  CHECK(back->run.empty());
  REQUIRE(back->tensors.size() == 3);
  for (const auto& [name, tensor] : later.tensors) {
    INFO(name);
    const auto& got = back->tensors.at(name);
    REQUIRE(got.rows() == tensor.rows());
    REQUIRE(got.cols() == tensor.cols());
    CHECK((tensor.size() == 0 ||
           std::memcmp(got.data(), tensor.data(), sizeof(float) * static_cast<std::size_t>(tensor.size())) == 0));
  }
  CHECK(back->counters == later.counters);

  CHECK_THROWS_AS(dinemo::io::WriteTrainingCheckpoint(dir, nm, Checkpoint(-1, 0, loss)), dinemo::Error);
  auto both = Checkpoint(1, 1, loss);
  both.tensors = {{"x", odd}};
  both.counters = {{"x", 1}};
  CHECK_THROWS_WITH(dinemo::io::WriteTrainingCheckpoint(dir, nm, both),
                    Catch::Contains("'x' is both a tensor and a counter"));
}

TEST_CASE("Training checkpoint: absent files give none, optional ones their defaults", "[io][checkpoint]") {
  const auto dir = dinemo::test::ScratchDir("checkpoint_absent");
  CHECK(!dinemo::io::ReadTrainingCheckpoint(dir));
  CHECK(!dinemo::io::ReadTrainingCheckpoint(dir / "missing"));
  const TrainedBanks t;
  Write(dir, t, Checkpoint(2, 8, "step\n"));
  const auto paths = dinemo::io::CheckpointPaths(dir);
  fs::remove(paths.loss);
  fs::remove(paths.mesh);  // a resume does not read the mesh
  dinemo::test::WriteText(paths.state, "{\"epoch\": 2}");
  const auto c = dinemo::io::ReadTrainingCheckpoint(dir);
  REQUIRE(c);
  CHECK(c->epoch == 2);
  CHECK(c->step == 0);
  CHECK(!c->loss_csv);
  CHECK(c->tensors.empty());
  fs::remove(paths.state);
  CHECK(!dinemo::io::ReadTrainingCheckpoint(dir));
}

TEST_CASE("Training checkpoint: loss.csv is cut to the steps of checkpoint.json", "[io][checkpoint]") {
  // A run killed between writing loss.csv and checkpoint.json leaves the rows of one more epoch.
  const auto dir = dinemo::test::ScratchDir("checkpoint_loss_rows");
  const TrainedBanks t;
  const std::string rows = "step,epoch\n0,0\n1,0\n2,1\n3,1\n";
  Write(dir, t, Checkpoint(1, 2, rows));
  const auto c = dinemo::io::ReadTrainingCheckpoint(dir);
  REQUIRE(c);
  CHECK(c->loss_csv == "step,epoch\n0,0\n1,0\n");
  Write(dir, t, Checkpoint(2, 4, rows));
  CHECK(dinemo::io::ReadTrainingCheckpoint(dir)->loss_csv == rows);
  Write(dir, t, Checkpoint(3, 6, rows));  // fewer rows than steps: kept as they are
  CHECK(dinemo::io::ReadTrainingCheckpoint(dir)->loss_csv == rows);
}

TEST_CASE("Training checkpoint: a malformed state names the file and the field", "[io][checkpoint]") {
  const auto dir = dinemo::test::ScratchDir("checkpoint_errors");
  const TrainedBanks t;
  Write(dir, t, Checkpoint(1, 4, "step\n"));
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
  expect("{\"epoch\": 1, \"threads\": 0}", "'threads'");
  expect("{\"epoch\": 1,", "not valid JSON");
  expect("[1, 4]", "JSON object");
  expect("{\"epoch\": 1, \"step\": 4, \"run\": [1]}", "'run'");
  expect("{\"epoch\": 1, \"step\": 4, \"run\": {\"--seed\": 7}}", "'run.--seed'");
  const auto with_state = [](const std::string& member) { return "{\"epoch\": 1, \"state\": {" + member + "}}"; };
  expect("{\"epoch\": 1, \"state\": [1]}", "'state'");
  expect(with_state("\"m\": 1.5"), "'state.m' must be a tensor");
  expect(with_state("\"m\": 18446744073709551615"), "'state.m' is out of range");
  expect(with_state("\"m\": {\"shape\": [1, 1]}"), "'state.m' must be a tensor");
  expect(with_state("\"m\": {\"shape\": [1, 1], \"float32\": \"AACAPw==\", \"x\": 1}"), "'state.m' must be a tensor");
  expect(with_state("\"m\": {\"shape\": [1], \"float32\": \"AACAPw==\"}"), "'state.m' needs a shape");
  expect(with_state("\"m\": {\"shape\": [-1, 1], \"float32\": \"AACAPw==\"}"), "'state.m' needs a shape");
  expect(with_state("\"m\": {\"shape\": [1, 1], \"float32\": 1}"), "'state.m'.float32 must be a base64 string");
  expect(with_state("\"m\": {\"shape\": [1, 1], \"float32\": \"AACAPw=\"}"), "'state.m'.float32 is not valid base64");
  expect(with_state("\"m\": {\"shape\": [1, 1], \"float32\": \"AA*APw==\"}"), "'state.m'.float32 is not valid base64");
  expect(with_state("\"m\": {\"shape\": [1, 2], \"float32\": \"AACAPw==\"}"), "'state.m' is 1x2 (8 bytes of float32) but holds 4 bytes");
  expect(with_state("\"m\": {\"shape\": [4611686018427387904, 4], \"float32\": \"\"}"), "'state.m' has a shape too large");
  expect(with_state("\"m\": {\"shape\": [1, 1], \"float32\": \"AADAfw==\"}"), "'state.m' holds a value that is not finite");
  // The same tensor as 1.0f reads back, once its digest (of the compact, key-sorted JSON) is given.
  const std::string one = "{\"m\":{\"float32\":\"AACAPw==\",\"shape\":[1,1]}}";
  expect(with_state("\"m\": {\"shape\": [1, 1], \"float32\": \"AACAPw==\"}"), "'state_sha256' is missing");
  dinemo::test::WriteText(state, "{\"epoch\": 1, \"state\": " + one + ", \"state_sha256\": \"" +
                                     dinemo::io::Sha256Bytes(one) + "\"}");
  CHECK(dinemo::io::ReadTrainingCheckpoint(dir)->tensors.at("m")(0, 0) == 1.0f);
}

namespace checkpoint_io_test {

// Synthetic examples: random feature maps and labels, enough to make every step differ.
std::vector<dinemo::train::TrainingExample> RandomExamples(int count, Eigen::Index num_vertices, int d_in,
                                                           std::uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f), x(0.0f, 80.0f), y(0.0f, 48.0f);
  std::vector<dinemo::train::TrainingExample> out;
  for (int e = 0; e < count; ++e) {
    dinemo::train::TrainingExample ex;
    std::vector<float> data(6 * 10 * static_cast<std::size_t>(d_in));
    for (auto& v : data) v = u(rng);
    ex.features = dinemo::FeatureMap<float>(6, 10, d_in, std::move(data), 8);
    for (Eigen::Index j = 0; j < num_vertices; ++j) {
      ex.vertex_xy.push_back(x(rng));
      ex.vertex_xy.push_back(y(rng));
      ex.visible.push_back(u(rng) < 0.4f);
    }
    ex.background_pixels = {static_cast<std::int32_t>(rng() % 30), static_cast<std::int32_t>(30 + rng() % 30)};
    out.push_back(std::move(ex));
  }
  return out;
}

// Train K epochs, write the checkpoint, read it back, import the state and train to the end.
dinemo::train::TrainingState ResumedAt(int k, const dinemo::train::TrainingState& initial,
                                       const std::vector<dinemo::train::TrainingExample>& data,
                                       dinemo::train::TrainingOptions options, const fs::path& dir,
                                       const TrainedBanks& t) {
  const int epochs = options.epochs;
  dinemo::train::TrainingState state = initial;
  options.epochs = k;
  dinemo::train::Train(state, data, options, [](const dinemo::train::TrainingStep&) { return true; });
  REQUIRE(state.epoch == k);
  auto c = Checkpoint(state.epoch, state.step, "step\n");
  auto fields = dinemo::train::ExportTrainingState(state);
  c.tensors = fields.tensors;
  c.counters = fields.counters;
  dinemo::io::WriteTrainingCheckpoint(dir, dinemo::train::NeuralMeshFromBanks(t.template_mesh, t.params, "car"), c);
  const auto back = dinemo::io::ReadTrainingCheckpoint(dir);
  REQUIRE(back);
  auto resumed = dinemo::train::ImportTrainingState({back->tensors, back->counters}, back->epoch, back->step,
                                                    dinemo::io::CheckpointPaths(dir).state.string());
  options.epochs = epochs;
  dinemo::train::Train(resumed, data, options, [](const dinemo::train::TrainingStep&) { return true; });
  return resumed;
}

template <typename M>
bool SameBits(const M& a, const M& b) {
  // memcmp of an empty matrix would read through its null data pointer.
  return a.rows() == b.rows() && a.cols() == b.cols() &&
         (a.size() == 0 || std::memcmp(a.data(), b.data(), sizeof(float) * static_cast<std::size_t>(a.size())) == 0);
}

bool SameState(const dinemo::train::TrainingState& a, const dinemo::train::TrainingState& b) {
  bool same = SameBits(a.params.vertex_bank, b.params.vertex_bank) &&
              SameBits(a.params.background_bank, b.params.background_bank) &&
              SameBits(a.params.head_weight, b.params.head_weight) && SameBits(a.params.head_bias, b.params.head_bias) &&
              a.adam.size() == b.adam.size() && a.momentum_next_background_row == b.momentum_next_background_row &&
              a.epoch == b.epoch && a.step == b.step;
  for (std::size_t i = 0; same && i < a.adam.size(); ++i)
    same = a.adam[i].step == b.adam[i].step && SameBits(a.adam[i].m, b.adam[i].m) && SameBits(a.adam[i].v, b.adam[i].v);
  return same;
}

}  // namespace checkpoint_io_test

TEST_CASE("Training resumed from a checkpoint ends bit for bit as the uninterrupted run", "[io][checkpoint][train]") {
  const auto dir = dinemo::test::ScratchDir("checkpoint_resume");
  const TrainedBanks t;
  const Eigen::Index n = t.template_mesh.NumVertices();
  const bool head = GENERATE(false, true);
  INFO((head ? "momentum update of the banks, Adam on a head" : "Adam on the banks"));
  dinemo::train::TrainingOptions o;
  o.epochs = 6;
  o.batch_size = 3;  // 7 examples: 3 steps per epoch, the last one short
  o.seed = 11;
  o.loss.exclusion_radius_px = 16;
  o.adam.learning_rate = 0.05;
  if (head) {
    o.momentum_update = true;
    o.loss.bank_gradients = false;
  }
  const auto data = RandomExamples(7, n, head ? 6 : 4, 5);
  dinemo::train::TrainingState initial;
  initial.params = dinemo::train::ContrastiveParameters<float>::Random(n, 5, 4, head ? 6 : 0, 3);

  dinemo::train::TrainingState straight = initial;
  int calls = 0;
  dinemo::train::Train(straight, data, o, [&](const dinemo::train::TrainingStep& s,
                                              const dinemo::train::TrainingState& state) {
    CHECK(s.step == calls++);
    CHECK(state.step == calls);
    CHECK(state.epoch == calls / 3);
    return true;
  });
  CHECK(calls == 18);
  CHECK(straight.epoch == 6);
  CHECK(straight.step == 18);
  if (head) {
    REQUIRE(straight.adam.size() == 4);
    CHECK(straight.adam[0].step == 0);  // the banks get no gradients
    CHECK(straight.adam[2].step == 18);
    CHECK(straight.momentum_next_background_row != 0);  // 2 per image into a bank of 5
  } else {
    REQUIRE(straight.adam.size() == 2);
    CHECK(straight.adam[0].step == 18);
  }

  for (int k : {1, 4}) {
    INFO("resumed after epoch " << k);
    const auto resumed = ResumedAt(k, initial, data, o, dir, t);
    CHECK(SameState(resumed, straight));
  }
  if (!head) {
    // What a checkpoint without the optimiser state gives: another model.
    auto params = initial.params;
    auto first = o;
    first.epochs = 4;
    dinemo::train::Train(params, data, first, [](const dinemo::train::TrainingStep&) { return true; });
    dinemo::train::Train(params, data, o, [](const dinemo::train::TrainingStep&) { return true; }, 4);
    CHECK_FALSE(SameBits(params.vertex_bank, straight.params.vertex_bank));
  }
}

TEST_CASE("LearnNeuralMesh resumed from a checkpoint gives the uninterrupted run's mesh", "[io][checkpoint][train]") {
  const auto dir = dinemo::test::ScratchDir("checkpoint_learn_resume");
  const TrainedBanks t;
  const Eigen::Index n = t.template_mesh.NumVertices();
  const dinemo::PinholeCamerad camera{1500.0, 1500.0, 168.0, 64.0, 336, 128};  // half of NeMo's car crop
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<dinemo::train::ZeroShotImage> images;
  for (int i = 0; i < 5; ++i) {
    dinemo::train::ZeroShotImage z;
    z.id = std::to_string(i);
    z.camera = camera;
    std::vector<float> data(16 * 42 * 4);
    for (auto& v : data) v = u(rng);
    z.features = dinemo::FeatureMap<float>(16, 42, 4, std::move(data), 8);
    z.mask.resize(16 * 42);
    for (std::size_t p = 0; p < z.mask.size(); ++p) z.mask[p] = (p % 42 > 10 && p % 42 < 32) ? 1 : 0;
    z.T_cam_obj = dinemo::ViewpointToPose(dinemo::Pascal3DViewpointd{1.3 * i, 0.2, 0.0, 5.0});
    images.push_back(std::move(z));
  }
  dinemo::train::TemplateFeatures templ;
  templ.views = dinemo::train::DefaultTemplateViews(2);
  templ.num_vertices = static_cast<int>(n);
  templ.features = dinemo::train::ContrastiveParameters<float>::Random(templ.NumViews() * n, 0, 4, 0, 2).vertex_bank;
  templ.visible.assign(templ.features.rows(), 1);
  dinemo::train::ZeroShotOptions o;
  o.labels = dinemo::train::LabelSource::kOracle;
  o.num_background = 6;
  o.seed = 4;
  o.training.epochs = 5;
  o.training.batch_size = 2;  // 3 steps per epoch
  o.training.seed = 4;
  o.training.loss.exclusion_radius_px = 16;

  std::optional<dinemo::train::TrainingState> last;
  const auto keep = [&](const dinemo::train::TrainingStep&, const dinemo::train::TrainingState& s) {
    last = s;
    return true;
  };
  const auto straight = dinemo::train::LearnNeuralMesh(images, t.template_mesh, templ, o, keep, "car");
  REQUIRE(last);
  CHECK(last->step == 15);

  for (int k : {2, 3}) {
    INFO("resumed after epoch " << k);
    auto first = o;
    first.training.epochs = k;
    last.reset();
    const auto partial = dinemo::train::LearnNeuralMesh(images, t.template_mesh, templ, first, keep, "car");
    REQUIRE(last);
    REQUIRE(last->epoch == k);
    CHECK_FALSE(SameBits(partial.vertex_features, straight.vertex_features));  // the epochs after k move it
    auto c = Checkpoint(last->epoch, last->step, "step\n");
    auto fields = dinemo::train::ExportTrainingState(*last);
    c.tensors = std::move(fields.tensors);
    c.counters = std::move(fields.counters);
    dinemo::io::WriteTrainingCheckpoint(dir, dinemo::train::NeuralMeshFromBanks(t.template_mesh, last->params, "car"),
                                        c);
    const auto back = dinemo::io::ReadTrainingCheckpoint(dir);
    REQUIRE(back);
    const auto state = dinemo::train::ImportTrainingState({back->tensors, back->counters}, back->epoch, back->step,
                                                          "checkpoint.json");
    const auto resumed = dinemo::train::LearnNeuralMesh(images, t.template_mesh, templ, o, keep, "car", &state);
    CHECK(SameBits(resumed.vertex_features, straight.vertex_features));
    CHECK(SameBits(resumed.background_features, straight.background_features));
    // A state without Adam's moments is not that run's: refused.
    auto fresh = state;
    fresh.adam.clear();
    CHECK_THROWS_WITH(dinemo::train::LearnNeuralMesh(images, t.template_mesh, templ, o, keep, "car", &fresh),
                      Catch::Contains("Adam's state of the vertex bank has taken 0"));
  }
}

TEST_CASE("A training state with a cut or changed field is refused by name", "[io][checkpoint][train]") {
  const auto dir = dinemo::test::ScratchDir("checkpoint_state_errors");
  const TrainedBanks t;
  const Eigen::Index n = t.template_mesh.NumVertices();
  dinemo::train::TrainingOptions o;
  o.epochs = 2;
  o.batch_size = 4;
  dinemo::train::TrainingState state;
  state.params = dinemo::train::ContrastiveParameters<float>::Random(n, 5, 4, 0, 3);
  const auto data = RandomExamples(4, n, 4, 2);
  dinemo::train::Train(state, data, o, [](const dinemo::train::TrainingStep&) { return true; });
  const auto fields = dinemo::train::ExportTrainingState(state);
  CHECK(fields.counters.at("adam.vertex_bank.step") == 2);

  const auto import = [&](const dinemo::train::TrainingStateFields& f) {
    return CheckpointError([&] { (void)dinemo::train::ImportTrainingState(f, 2, 2, "run/checkpoint.json"); });
  };
  CHECK(import(fields).empty());
  const auto refused = [&](const std::function<void(dinemo::train::TrainingStateFields&)>& change,
                           const std::string& message) {
    auto f = fields;
    change(f);
    const std::string msg = import(f);
    INFO(msg);
    CHECK(msg.find("run/checkpoint.json: ") == 0);
    CHECK(msg.find(message) != std::string::npos);
  };
  refused([n](auto& f) { f.tensors.at("adam.vertex_bank.m").conservativeResize(n - 1, 4); },
          dinemo::test::Cat("'adam.vertex_bank.m' is ", std::to_string(n - 1), "x4, expected ", std::to_string(n), "x4"));
  refused([](auto& f) { f.tensors.at("adam.background_bank.v")(1, 2) = -1.0f; },
          "'adam.background_bank.v' holds a negative second moment");
  refused([](auto& f) { f.tensors.at("adam.background_bank.v")(0, 0) = std::numeric_limits<float>::infinity(); },
          "'adam.background_bank.v' holds a value that is not finite");
  refused([](auto& f) { f.tensors.erase("adam.vertex_bank.v"); },
          "the Adam state of 'vertex_bank' needs 'adam.vertex_bank.m', 'adam.vertex_bank.v' and");
  refused([](auto& f) { f.counters.at("adam.vertex_bank.step") = 3; }, "'adam.vertex_bank.step' is 3, expected 1 to");
  refused([](auto& f) { f.counters.at("momentum.next_background_row") = 5; },
          "'momentum.next_background_row' is 5, outside the background bank of 5 rows");
  refused([](auto& f) { f.tensors["adam.head_weight.m"] = f.tensors.at("vertex_bank"); },
          "the Adam state of 'head_weight' needs");
  refused([](auto& f) { f.tensors["momentum"] = f.tensors.at("vertex_bank"); },
          "'momentum' is not a tensor of a training state");
  refused([](auto& f) { f.counters["adam.step"] = 1; }, "'adam.step' is not a counter of a training state");
  refused([](auto& f) { f.tensors.erase("vertex_bank"); }, "the training state has no 'vertex_bank'");
  refused([](auto& f) { f.tensors.at("background_bank").conservativeResize(5, 3); },
          "'background_bank' is 5x3, expected K x 4");

  // Through the file: a field cut short in checkpoint.json is named there.
  auto c = Checkpoint(2, 2, "step\n");
  c.tensors = fields.tensors;
  c.counters = fields.counters;
  Write(dir, t, c);
  const auto path = dinemo::io::CheckpointPaths(dir).state;
  std::string text = dinemo::test::ReadAll(path);
  const std::string key = "\"adam.vertex_bank.m\":{\"float32\":\"";
  const auto at = text.find(key);
  REQUIRE(at != std::string::npos);
  text.erase(at + key.size(), 8);
  dinemo::test::WriteText(path, text);
  const std::string msg = CheckpointError([&] { (void)dinemo::io::ReadTrainingCheckpoint(dir); });
  INFO(msg);
  CHECK(msg.find("checkpoint.json: field 'state.adam.vertex_bank.m' is ") != std::string::npos);
  CHECK(msg.find(" but holds ") != std::string::npos);
}

TEST_CASE("A checkpoint's state is checked against its digest, and a resume against its run", "[io][checkpoint]") {
  const auto dir = dinemo::test::ScratchDir("checkpoint_digest");
  const TrainedBanks t;
  auto c = Checkpoint(2, 4, "step\n");
  c.run = {{"--labels", "raw"}, {"--seed", "7"}};
  c.tensors["vertex_bank"] = t.params.vertex_bank;
  c.counters["adam.vertex_bank.step"] = 4;
  c.counters["adam.background_bank.step"] = 4;
  Write(dir, t, c);
  const auto path = dinemo::io::CheckpointPaths(dir).state;
  const std::string text = dinemo::test::ReadAll(path);
  // The digest is the SHA-256 of the state as written (compact JSON, sorted keys).
  const auto state_at = text.find("\"state\":");
  const auto digest_at = text.find("\"state_sha256\":\"");
  REQUIRE(state_at != std::string::npos);
  REQUIRE(digest_at != std::string::npos);
  const std::string state = text.substr(state_at + 8, digest_at - 1 - (state_at + 8));
  CHECK(text.substr(digest_at + 16, 64) == dinemo::io::Sha256Bytes(state));
  const auto back = dinemo::io::ReadTrainingCheckpoint(dir);
  REQUIRE(back);

  // A counter changed in place (valid JSON, same length) is refused by the digest.
  std::string changed = text;
  const auto step_at = changed.find("\"adam.vertex_bank.step\":4");
  REQUIRE(step_at != std::string::npos);
  changed[step_at + 24] = '5';
  dinemo::test::WriteText(path, changed);
  CHECK(CheckpointError([&] { (void)dinemo::io::ReadTrainingCheckpoint(dir); })
            .find("checkpoint.json: 'state' does not match its digest 'state_sha256'") != std::string::npos);
  dinemo::test::WriteText(path, text);

  // The run that continues it: the same settings, and epochs, steps and Adam's steps that agree.
  const auto continues = [&](const dinemo::io::TrainingCheckpoint& k, const std::map<std::string, std::string>& run,
                             int steps_per_epoch) {
    return CheckpointError([&] { dinemo::io::CheckCheckpointContinues(k, run, steps_per_epoch, dir, "train --resume"); });
  };
  CHECK(continues(*back, c.run, 2).empty());
  CHECK(continues(*back, {{"--labels", "bidirectional"}, {"--seed", "7"}}, 2)
            .find("was made with --labels 'raw', this run has 'bidirectional'") != std::string::npos);
  CHECK(continues(*back, {{"--labels", "raw"}, {"--views", "12"}}, 2)
            .find("was made with --views '(not recorded)'") != std::string::npos);
  CHECK(continues(*back, c.run, 3).find("epoch 2 and step 4 disagree (3 steps per epoch)") != std::string::npos);
  auto stale = *back;
  stale.counters["adam.background_bank.step"] = 3;
  CHECK(continues(stale, c.run, 2).find("'state.adam.background_bank.step' is 3, expected the 4 steps done") !=
        std::string::npos);
  auto bare = *back;
  bare.run.clear();
  CHECK(continues(bare, c.run, 2).find("records no settings") != std::string::npos);
}
