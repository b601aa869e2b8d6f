// Part-contrastive loss: PyTorch autograd oracle (loss, gradients, Adam steps, momentum update),
// naive twin, analytic values, threads, float vs double, input errors.
#include <catch2/catch.hpp>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "dinemo/core/cuboid_template.hpp"
#include "dinemo/train.hpp"
// The double loss (compared with the naive twin at double precision) is not among the static
// library's instances: its definitions come from the .ipp, as core/config.hpp describes.
#include "dinemo/train/part_contrastive_loss.ipp"
#include "test_support.hpp"
#include "part_contrastive_naive.hpp"

namespace {

namespace fs = std::filesystem;
using namespace dinemo::train;

template <typename Scalar>
struct Batch {
  ContrastiveParameters<Scalar> params;
  std::vector<dinemo::FeatureMap<Scalar>> maps;
  std::vector<std::vector<float>> xy;
  std::vector<std::vector<std::uint8_t>> visible;
  std::vector<std::vector<std::int32_t>> bg;
  std::vector<ContrastiveSample<Scalar>> samples;
};

// N vertices spread over a 48×72 px image (6×9 feature map at stride 8); about 60% visible, a
// few visible ones outside the map, some invisible ones with NaN positions.
template <typename Scalar>
Batch<Scalar> MakeBatch(int num_samples, int n, int k, int d, int d_in, unsigned seed) {
  Batch<Scalar> b;
  b.params = ContrastiveParameters<Scalar>::Random(n, k, d, d_in, seed);
  if (d_in > 0) b.params.head_bias.setConstant(Scalar(0.05));
  b.params.vertex_bank *= Scalar(1.7);  // raw rows off the sphere: the normalisation is in the graph
  std::mt19937 rng(seed + 1);
  std::uniform_real_distribution<double> ux(-4.0, 76.0), uy(-4.0, 52.0), u01(0.0, 1.0);
  std::normal_distribution<double> n01;
  const int h = 6, w = 9, din = d_in > 0 ? d_in : d;
  for (int s = 0; s < num_samples; ++s) {
    dinemo::FeatureMap<Scalar> fm(h, w, din, 8);
    for (std::size_t i = 0; i < static_cast<std::size_t>(h * w * din); ++i) fm.data()[i] = Scalar(n01(rng));
    b.maps.push_back(std::move(fm));
    std::vector<float> xy(2 * n);
    std::vector<std::uint8_t> vis(n);
    for (int j = 0; j < n; ++j) {
      xy[2 * j] = static_cast<float>(ux(rng));
      xy[2 * j + 1] = static_cast<float>(uy(rng));
      vis[j] = u01(rng) < 0.6;
      if (!vis[j] && u01(rng) < 0.2) xy[2 * j] = std::numeric_limits<float>::quiet_NaN();
    }
    b.xy.push_back(xy);
    b.visible.push_back(vis);
    std::vector<std::int32_t> bg;
    for (int q = 0; q < 4 + s; ++q) bg.push_back(static_cast<std::int32_t>(rng() % (h * w)));
    b.bg.push_back(bg);
  }
  for (int s = 0; s < num_samples; ++s) {
    const auto& fm = b.maps[s];
    b.samples.push_back({{fm.data(), fm.height(), fm.width(), fm.dim()}, 8, b.xy[s], b.visible[s], b.bg[s]});
  }
  return b;
}

PartContrastiveOptions TestOptions() {
  PartContrastiveOptions o;
  o.exclusion_radius_px = 12.0;  // some vertices excluded, most not
  o.temperature = 0.2;           // logits of a few units: a non-degenerate softmax
  return o;
}

// ---- raw float64 arrays with a shape header, shared with the oracle script ----
void WriteArray(const fs::path& p, const std::vector<std::int64_t>& shape, const std::vector<double>& v) {
  std::ofstream f(p, std::ios::binary);
  const std::int64_t nd = static_cast<std::int64_t>(shape.size());
  f.write(reinterpret_cast<const char*>(&nd), 8);
  f.write(reinterpret_cast<const char*>(shape.data()), static_cast<std::streamsize>(8 * shape.size()));
  f.write(reinterpret_cast<const char*>(v.data()), static_cast<std::streamsize>(8 * v.size()));
  REQUIRE(f.good());
}
template <typename M>
void WriteMatrix(const fs::path& p, const M& m) {
  std::vector<double> v;
  for (Eigen::Index r = 0; r < m.rows(); ++r)
    for (Eigen::Index c = 0; c < m.cols(); ++c) v.push_back(double(m(r, c)));
  WriteArray(p, {m.rows(), m.cols()}, v);
}
Eigen::MatrixXd ReadArray(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  REQUIRE(f.good());
  std::int64_t nd = 0;
  f.read(reinterpret_cast<char*>(&nd), 8);
  std::vector<std::int64_t> shape(static_cast<std::size_t>(nd));
  f.read(reinterpret_cast<char*>(shape.data()), 8 * nd);
  const std::int64_t rows = nd >= 1 ? shape[0] : 1, cols = nd >= 2 ? shape[1] : 1;
  Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> m(rows, cols);
  f.read(reinterpret_cast<char*>(m.data()), 8 * rows * cols);
  REQUIRE(f.good());
  return m;
}

// Element-wise relative agreement; entries far below the tensor's scale compare against the scale.
template <typename A>
void CheckClose(const A& got, const Eigen::MatrixXd& want, double rel, const std::string& what) {
  INFO(what);
  REQUIRE(got.rows() == want.rows());
  REQUIRE(got.cols() == want.cols());
  const double scale = std::max(want.cwiseAbs().maxCoeff(), 1e-300);
  double worst = 0;
  for (Eigen::Index r = 0; r < want.rows(); ++r)
    for (Eigen::Index c = 0; c < want.cols(); ++c) {
      const double err = std::abs(double(got(r, c)) - want(r, c));
      worst = std::max(worst, err / std::max(std::abs(want(r, c)), 1e-3 * scale));
    }
  INFO("worst relative error " << worst);
  CHECK(worst <= rel);
}


}  // namespace

namespace {
const AdamOptions kAdam{0.01, 0.9, 0.999, 1e-8, 0.0};
constexpr int kAdamSteps = 3;

// Writes the inputs of one oracle case (with or without a head) to `dir`.
void WriteOracleCase(const fs::path& dir, const Batch<double>& b, bool head) {
  const auto opt = TestOptions();
  {
    std::ofstream meta(dir / "meta.txt");
    meta.precision(17);
    meta << "temperature " << opt.temperature << "\nexclusion_radius_px " << opt.exclusion_radius_px
         << "\nclutter_log_scale " << opt.clutter_log_scale << "\nclutter_weight " << opt.clutter_weight
         << "\nhas_head " << (head ? 1 : 0) << "\nnum_samples " << b.samples.size()
         << "\nadam_lr " << kAdam.learning_rate << "\nadam_beta1 " << kAdam.beta1 << "\nadam_beta2 "
         << kAdam.beta2 << "\nadam_eps " << kAdam.epsilon << "\nadam_steps " << kAdamSteps
         << "\nmomentum 0.9\n";
  }
  WriteMatrix(dir / "vertex_bank.f64", b.params.vertex_bank);
  WriteMatrix(dir / "background_bank.f64", b.params.background_bank);
  if (head) {
    WriteMatrix(dir / "head_weight.f64", b.params.head_weight);
    WriteArray(dir / "head_bias.f64", {b.params.head_bias.size()},
               std::vector<double>(b.params.head_bias.data(), b.params.head_bias.data() + b.params.head_bias.size()));
  }
  for (std::size_t s = 0; s < b.samples.size(); ++s) {
    const auto& fm = b.maps[s];
    std::string p = "s";  // (not a chain of operator+: GCC 12 -Wrestrict false positive)
    p += std::to_string(s);
    p += '_';
    WriteArray(dir / (p + "features.f64"), {fm.height(), fm.width(), fm.dim()},
               std::vector<double>(fm.data(), fm.data() + fm.values().size()));
    WriteArray(dir / (p + "stride.f64"), {1}, {8.0});
    WriteArray(dir / (p + "xy.f64"), {static_cast<std::int64_t>(b.xy[s].size() / 2), 2},
               std::vector<double>(b.xy[s].begin(), b.xy[s].end()));
    WriteArray(dir / (p + "visible.f64"), {static_cast<std::int64_t>(b.visible[s].size())},
               std::vector<double>(b.visible[s].begin(), b.visible[s].end()));
    WriteArray(dir / (p + "bg.f64"), {static_cast<std::int64_t>(b.bg[s].size())},
               std::vector<double>(b.bg[s].begin(), b.bg[s].end()));
  }
}

void CheckAgainstOracle(const fs::path& dir, Batch<double> b, bool head) {
  PartContrastiveLoss<double> loss(TestOptions());
  ContrastiveGradients<double> g;
  const LossTerms t = loss.Evaluate(b.params, b.samples, &g);
  CHECK(t.num_dropped > 0);  // the batch exercises the out-of-map rule
  const Eigen::MatrixXd terms = ReadArray(dir / "out_terms.f64");
  CHECK(t.loss == Approx(terms(0, 0)).epsilon(1e-5));
  CHECK(t.cross_entropy == Approx(terms(1, 0)).epsilon(1e-5));
  CHECK(t.clutter_similarity == Approx(terms(2, 0)).epsilon(1e-5));
  CheckClose(g.vertex_bank, ReadArray(dir / "out_grad_vertex_bank.f64"), 1e-5, "d/d vertex bank");
  CheckClose(g.background_bank, ReadArray(dir / "out_grad_background_bank.f64"), 1e-5, "d/d background bank");
  if (head) {
    CheckClose(g.head_weight, ReadArray(dir / "out_grad_head_weight.f64"), 1e-5, "d/d head weight");
    CheckClose(g.head_bias, ReadArray(dir / "out_grad_head_bias.f64"), 1e-5, "d/d head bias");
  }

  // Momentum update from the initial parameters (before Adam moves them).
  {
    auto p = b.params;
    MomentumBankUpdate<double> momentum(MomentumOptions{0.9});
    momentum.Update(p, b.samples, loss);
    CheckClose(p.vertex_bank, ReadArray(dir / "out_momentum_vertex.f64"), 1e-5, "momentum vertex bank");
    // FIFO: 4 + 5 + 6 = 15 background features into 12 rows: wrapped to row 3, and the last
    // sample's last feature sits in row 2.
    CHECK(momentum.next_background_row() == 3);
    RowMatrix<double> pos, bgf;
    std::vector<Eigen::Index> ids;
    loss.Project(b.params, b.samples.back(), pos, ids, bgf);
    CHECK((p.background_bank.row(2) - bgf.row(bgf.rows() - 1)).norm() < 1e-12);
  }

  AdamOptimizer<double> optimizer(kAdam);
  for (int step = 0; step < kAdamSteps; ++step) {
    loss.Evaluate(b.params, b.samples, &g);
    optimizer.Step(b.params, g);
  }
  CHECK(optimizer.StepCount() == kAdamSteps);
  CheckClose(b.params.vertex_bank, ReadArray(dir / "out_adam_vertex_bank.f64"), 1e-5, "Adam vertex bank");
  CheckClose(b.params.background_bank, ReadArray(dir / "out_adam_background_bank.f64"), 1e-5, "Adam background bank");
  if (head) {
    CheckClose(b.params.head_weight, ReadArray(dir / "out_adam_head_weight.f64"), 1e-5, "Adam head weight");
    CheckClose(b.params.head_bias, ReadArray(dir / "out_adam_head_bias.f64"), 1e-5, "Adam head bias");
  }
}
}  // namespace

TEST_CASE("part-contrastive loss, gradients, Adam and momentum match PyTorch autograd", "[train][oracle]") {
  // Both cases go to one python process (torch's import dominates the run time).
  const auto plain = MakeBatch<double>(3, 40, 12, 8, 0, 11u);
  const auto head = MakeBatch<double>(3, 40, 12, 8, 10, 21u);
  const fs::path dir_plain = dinemo::test::ScratchDir("torch_contrastive");
  const fs::path dir_head = dinemo::test::ScratchDir("torch_contrastive_head");
  WriteOracleCase(dir_plain, plain, false);
  WriteOracleCase(dir_head, head, true);
  const std::string cmd = dinemo::test::Python() + " \"" +
                          (dinemo::test::SourceDir() / "tests/oracles/torch_part_contrastive.py").string() +
                          "\" \"" + dir_plain.string() + "\" \"" + dir_head.string() + "\"";
  REQUIRE(std::system(cmd.c_str()) == 0);
  // (No SECTIONs: Catch would rerun the setup, and python, once per section.)
  {
    INFO("without a head");
    CheckAgainstOracle(dir_plain, plain, false);
  }
  {
    INFO("with a projection head");
    CheckAgainstOracle(dir_head, head, true);
  }
}

TEST_CASE("part-contrastive loss: GEMM version matches the naive twin", "[train][naive]") {
  for (const int d_in : {0, 10}) {
    for (const bool bank : {true, false}) {
      for (const int threads : {1, 2, 3}) {
        auto b = MakeBatch<double>(4, 30, 7, 6, d_in, 5u);
        auto opt = TestOptions();
        opt.bank_gradients = bank;
        opt.num_threads = threads;
        ContrastiveGradients<double> g, gn;
        PartContrastiveLoss<double> loss(opt);
        const auto t = loss.Evaluate(b.params, b.samples, &g);
        const auto tn = EvaluatePartContrastiveLossNaive<double>(opt, b.params, b.samples, &gn);
        CHECK(t.loss == Approx(tn.loss).epsilon(1e-12));
        CHECK(t.num_positives == tn.num_positives);
        CHECK(t.num_dropped == tn.num_dropped);
        CHECK(t.num_background == tn.num_background);
        CHECK(g.vertex_bank.size() == (bank ? 30 * 6 : 0));
        if (bank) {
          CheckClose(g.vertex_bank, gn.vertex_bank, 1e-10, "vertex bank");
          CheckClose(g.background_bank, gn.background_bank, 1e-10, "background bank");
        }
        if (d_in) {
          CheckClose(g.head_weight, gn.head_weight, 1e-10, "head weight");
          CheckClose(g.head_bias, gn.head_bias, 1e-10, "head bias");
        }
        // The loss alone (no gradient) is the same number.
        CHECK(loss.Evaluate(b.params, b.samples).loss == Approx(t.loss).epsilon(1e-14));
      }
    }
  }
}

TEST_CASE("part-contrastive loss: float agrees with double", "[train][float]") {
  auto bd = MakeBatch<double>(3, 50, 20, 16, 24, 9u);
  auto bf = MakeBatch<float>(3, 50, 20, 16, 24, 9u);  // same draws, rounded to float
  PartContrastiveLoss<double> ld(TestOptions());
  PartContrastiveLoss<float> lf(TestOptions());
  ContrastiveGradients<double> gd;
  ContrastiveGradients<float> gf;
  const auto td = ld.Evaluate(bd.params, bd.samples, &gd);
  const auto tf = lf.Evaluate(bf.params, bf.samples, &gf);
  CHECK(tf.loss == Approx(td.loss).epsilon(1e-5));
  CHECK((gf.vertex_bank.cast<double>() - gd.vertex_bank).norm() <= 1e-4 * gd.vertex_bank.norm());
  CHECK((gf.head_weight.cast<double>() - gd.head_weight).norm() <= 1e-4 * gd.head_weight.norm());
}

TEST_CASE("part-contrastive loss: analytic values", "[train][analytic]") {
  // Two vertices, D = 2, T = 1, no background: f = e1, V = (e1, e2) -> CE = log(1 + e^-1).
  dinemo::FeatureMap<double> fm(1, 2, 2, 8);
  fm.data()[0] = 3.0;  // pixel 0: (3, 0) normalises to e1
  fm.data()[2] = 0.0, fm.data()[3] = 1.0;
  ContrastiveParameters<double> p;
  p.vertex_bank = RowMatrix<double>::Identity(2, 2);
  p.background_bank.resize(0, 2);
  const std::vector<float> xy = {4, 4, 12, 4};
  const std::vector<std::uint8_t> vis = {1, 0};
  const std::vector<std::int32_t> none;
  const std::vector<ContrastiveSample<double>> s = {{{fm.data(), 1, 2, 2}, 8, xy, vis, none}};
  PartContrastiveOptions o;
  o.temperature = 1.0;
  o.exclusion_radius_px = 7.9;  // vertex 1 is 8 px away: a negative
  ContrastiveGradients<double> g;
  auto t = PartContrastiveLoss<double>(o).Evaluate(p, s, &g);
  CHECK(t.loss == Approx(std::log1p(std::exp(-1.0))).epsilon(1e-14));
  // d/dv1 = softmax_1 · f = e1 / (1 + e); its component along v1 = e2 is projected out.
  CHECK(g.vertex_bank(1, 0) == Approx(1.0 / (1.0 + std::exp(1.0))).epsilon(1e-14));
  CHECK(g.vertex_bank(1, 1) == Approx(0.0).margin(1e-15));
  o.exclusion_radius_px = 8.0;  // now within the radius: no negative left, CE = 0
  t = PartContrastiveLoss<double>(o).Evaluate(p, s, &g);
  CHECK(t.loss == Approx(0.0).margin(1e-15));
  // One background row at logit <e1, e1>/T + log 0.005 = 1 + log 0.005.
  p.background_bank = RowMatrix<double>::Ones(1, 2) * 0.0;
  p.background_bank(0, 0) = 2.0;
  t = PartContrastiveLoss<double>(o).Evaluate(p, s, &g);
  CHECK(t.loss == Approx(std::log1p(0.005)).epsilon(1e-12));
}

TEST_CASE("part-contrastive loss: bad input throws dinemo::Error", "[train][errors]") {
  auto b = MakeBatch<double>(1, 10, 3, 4, 0, 3u);
  PartContrastiveOptions o;
  o.temperature = 0;
  CHECK_THROWS_AS(PartContrastiveLoss<double>(o), dinemo::Error);
  PartContrastiveLoss<double> loss;
  auto s = b.samples;
  s[0].visible = std::span<const std::uint8_t>(b.visible[0].data(), 9);
  CHECK_THROWS_AS(loss.Evaluate(b.params, s), dinemo::Error);
  s = b.samples;
  const std::vector<std::int32_t> bad_bg = {1000};
  s[0].background_pixels = bad_bg;
  CHECK_THROWS_AS(loss.Evaluate(b.params, s), dinemo::Error);
  auto p = b.params;
  p.background_bank.resize(3, 5);
  CHECK_THROWS_AS(loss.Evaluate(p, b.samples), dinemo::Error);
  p = b.params;
  p.vertex_bank(0, 0) = std::nan("");
  CHECK_THROWS_AS(loss.Evaluate(p, b.samples), dinemo::Error);
  AdamOptions a;
  a.beta1 = 1.0;
  CHECK_THROWS_AS(AdamOptimizer<double>(a), dinemo::Error);
  CHECK_THROWS_AS(MomentumBankUpdate<double>(MomentumOptions{1.0}), dinemo::Error);
}

TEST_CASE("banks go to and from a neural mesh as unit rows", "[train][mesh]") {
  dinemo::NeuralMesh<float> mesh;
  mesh.mesh = dinemo::BuildCuboidTemplate<float>(dinemo::CarBox(), 100);
  const auto n = mesh.NumVertices();
  auto p = ContrastiveParameters<float>::Random(n, 6, 16, 0, 4);
  p.vertex_bank *= 3.0f;  // raw rows are not unit
  WriteBanksToNeuralMesh(p, mesh);
  CHECK_NOTHROW(mesh.Check());
  CHECK((mesh.vertex_features.row(5) - p.vertex_bank.row(5) / p.vertex_bank.row(5).norm()).norm() < 1e-6f);
  const auto q = ParametersFromNeuralMesh(mesh);
  CHECK(q.NumVertices() == n);
  CHECK(q.NumBackground() == 6);
  CHECK_FALSE(q.HasHead());
  auto wrong = ContrastiveParameters<float>::Random(n + 1, 6, 16);
  CHECK_THROWS_AS(WriteBanksToNeuralMesh(wrong, mesh), dinemo::Error);
}
