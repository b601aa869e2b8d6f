// The backbone's fast kernels and graph against their naive twins (cnn_naive.hpp).
#include <catch2/catch.hpp>

#include <cmath>
#include <limits>
#include <random>

#include "backbone/cnn_naive.hpp"
#include "backbone/tiny_model.hpp"
#include "dinemo/backbone.hpp"
#include "test_support.hpp"

namespace {

using dinemo::backbone::ConvAxis;
using dinemo::backbone::ConvGeometry;
constexpr float kInf = std::numeric_limits<float>::infinity();

std::vector<float> Random(std::size_t n, std::uint32_t seed, float lo = -1.0f, float hi = 1.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(lo, hi);
  std::vector<float> v(n);
  for (auto& x : v) x = u(rng);
  return v;
}

double MaxAbsDiff(const std::vector<float>& a, const float* b) {
  double m = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(static_cast<double>(a[i]) - b[i]));
  return m;
}

ConvGeometry Geometry(int in_h, int in_w, int in_c, int out_c, int k, int s, int d, bool same) {
  const auto ah = ConvAxis(in_h, k, s, d, same, 0, 0);
  const auto aw = ConvAxis(in_w, k, s, d, same, 0, 0);
  return {in_h, in_w, in_c, ah.out, aw.out, out_c, k, k, s, s, d, d, ah.pad_before, aw.pad_before};
}

}  // namespace

TEST_CASE("backbone: ConvAxis follows Keras' same and valid rules", "[backbone]") {
  // same: out = ceil(in / s); the odd padding pixel goes after (TF).
  CHECK(ConvAxis(224, 3, 2, 1, true, 0, 0).out == 112);
  CHECK(ConvAxis(224, 3, 2, 1, true, 0, 0).pad_before == 0);  // total 1 → 0 before, 1 after
  CHECK(ConvAxis(7, 3, 1, 1, true, 0, 0).pad_before == 1);
  CHECK(ConvAxis(7, 3, 2, 1, true, 0, 0).out == 4);
  CHECK(ConvAxis(9, 3, 1, 2, true, 0, 0).pad_before == 2);
  // valid after MobileNetV2's ZeroPadding2D((0, 1)): floor(in / 2) for any in.
  CHECK(ConvAxis(224, 3, 2, 1, false, 0, 1).out == 112);
  CHECK(ConvAxis(13, 3, 2, 1, false, 0, 1).out == 6);
  CHECK(ConvAxis(2, 3, 1, 1, false, 0, 0).out == 0);  // too small
}

TEST_CASE("backbone: Conv2D equals the direct loops", "[backbone]") {
  struct Case {
    int h, w, cin, cout, k, s, d;
    bool same;
  };
  const Case cases[] = {{9, 7, 5, 6, 1, 1, 1, true},  {9, 7, 5, 6, 1, 2, 1, true},  {11, 8, 3, 8, 3, 2, 1, true},
                        {11, 8, 3, 8, 3, 2, 1, false}, {10, 9, 4, 3, 3, 1, 2, true},  {6, 13, 2, 5, 5, 1, 1, false},
                        {33, 17, 16, 24, 1, 1, 1, false}};
  int seed = 1;
  for (const auto& c : cases) {
    for (int threads : {1, 2}) {
      CAPTURE(c.h, c.w, c.cin, c.cout, c.k, c.s, c.d, c.same, threads);
      const ConvGeometry g = Geometry(c.h, c.w, c.cin, c.cout, c.k, c.s, c.d, c.same);
      const auto in = Random(static_cast<std::size_t>(c.h) * c.w * c.cin, seed++);
      const auto kernel = Random(static_cast<std::size_t>(c.k) * c.k * c.cin * c.cout, seed++);
      const auto bias = Random(static_cast<std::size_t>(c.cout), seed++);
      // The kernel's own layout: out_c × (kh·kw·in_c).
      const std::size_t K = static_cast<std::size_t>(c.k) * c.k * c.cin;
      std::vector<float> w(K * c.cout);
      for (std::size_t r = 0; r < K; ++r)
        for (int o = 0; o < c.cout; ++o) w[o * K + r] = kernel[r * c.cout + o];
      for (const auto& [lo, hi] : {std::pair{-kInf, kInf}, std::pair{0.0f, 0.5f}}) {
        const auto ref = dinemo::test::NaiveConv2D(in, g, kernel, bias, lo, hi);
        std::vector<float> out(ref.size(), -7.0f), scratch;
        dinemo::backbone::Conv2D(in.data(), g, w.data(), bias.data(), lo, hi, out.data(), scratch, threads);
        CHECK(MaxAbsDiff(ref, out.data()) < 1e-5);
      }
    }
  }
}

TEST_CASE("backbone: DepthwiseConv2D equals the direct loops", "[backbone]") {
  struct Case {
    int h, w, c, k, s, d;
    bool same;
  };
  const Case cases[] = {{9, 7, 5, 3, 1, 1, true},   {9, 7, 5, 3, 2, 1, true},  {12, 10, 16, 3, 2, 1, false},
                        {8, 8, 3, 3, 1, 2, true},    {5, 11, 7, 5, 1, 1, true}, {1, 1, 4, 3, 1, 1, true}};
  int seed = 100;
  for (const auto& c : cases) {
    for (int threads : {1, 2}) {
      CAPTURE(c.h, c.w, c.c, c.k, c.s, c.d, c.same, threads);
      const ConvGeometry g = Geometry(c.h, c.w, c.c, c.c, c.k, c.s, c.d, c.same);
      const auto in = Random(static_cast<std::size_t>(c.h) * c.w * c.c, seed++);
      const auto kernel = Random(static_cast<std::size_t>(c.k) * c.k * c.c, seed++);
      const auto bias = Random(static_cast<std::size_t>(c.c), seed++);
      const auto ref = dinemo::test::NaiveDepthwise(in, g, kernel, bias, 0.0f, 6.0f);
      std::vector<float> out(ref.size(), -7.0f);
      dinemo::backbone::DepthwiseConv2D(in.data(), g, kernel.data(), bias.data(), 0.0f, 6.0f, out.data(), threads);
      CHECK(MaxAbsDiff(ref, out.data()) < 1e-5);
    }
  }
}

TEST_CASE("backbone: the folded graph equals the unfolded layers", "[backbone]") {
  const auto m = dinemo::test::MakeTinyModel();
  const auto path = m.Write(dinemo::test::ScratchDir("backbone_tiny_graph"));
  const auto model = dinemo::backbone::ReadTfjsLayersModel(path);
  const int H = 9, W = 7;
  const auto x = Random(static_cast<std::size_t>(H) * W * 3, 5);

  // Layer by layer, Keras' semantics, nothing folded.
  const auto bn = [&](std::vector<float> v, const std::string& n) {
    dinemo::test::NaiveBatchNorm(v, 4, m.W(n + "/gamma").values, m.W(n + "/beta").values,
                                 m.W(n + "/moving_mean").values, m.W(n + "/moving_variance").values, 1e-3);
    return v;
  };
  const auto clamp = [](std::vector<float> v, float lo, float hi) {
    for (auto& e : v) e = std::min(std::max(e, lo), hi);
    return v;
  };
  // pad (0,1),(0,1) then 3×3/2 valid: 10×8 → 4×3; the reads past the input are the padding zeros.
  const ConvGeometry g1{H, W, 3, 4, 3, 4, 3, 3, 2, 2, 1, 1, 0, 0};
  const auto bn1 = bn(dinemo::test::NaiveConv2D(x, g1, m.W("conv1/kernel").values, {}, -kInf, kInf), "bn1");
  const auto relu1 = clamp(bn1, 0.0f, 6.0f);
  const ConvGeometry g2{4, 3, 4, 4, 3, 4, 3, 3, 1, 1, 1, 1, 1, 1};
  const auto relu2 =
      clamp(bn(dinemo::test::NaiveDepthwise(relu1, g2, m.W("dw/depthwise_kernel").values, {}, -kInf, kInf), "bn2"),
            0.0f, kInf);
  const ConvGeometry g3{4, 3, 4, 4, 3, 4, 1, 1, 1, 1, 1, 1, 0, 0};
  const auto bn3 =
      bn(dinemo::test::NaiveConv2D(relu2, g3, m.W("pw/kernel").values, m.W("pw/bias").values, -kInf, kInf), "bn3");
  std::vector<float> add(bn3.size());
  for (std::size_t i = 0; i < add.size(); ++i) add[i] = relu1[i] + bn3[i];

  SECTION("everything folded") {
    dinemo::backbone::CnnGraph graph(model, {"add"});
    CHECK(graph.NumOps() == 5);  // input, conv1+bn1+relu1 (+pad), dw+bn2+relu2, pw+bn3, add
    for (int threads : {1, 2}) {
      graph.Forward(x.data(), H, W, threads);
      const auto y = graph.Output(0);
      REQUIRE(y.height == 4);
      REQUIRE(y.width == 3);
      REQUIRE(y.channels == 4);
      CHECK(graph.OutputStride(0) == 2);
      CHECK(MaxAbsDiff(add, y.data) < 1e-5);
    }
  }
  SECTION("requested intermediates are not folded away") {
    dinemo::backbone::CnnGraph graph(model, {"pad", "bn1", "relu2", "add"});
    graph.Forward(x.data(), H, W);
    REQUIRE(graph.Output(0).height == 10);
    REQUIRE(graph.Output(0).width == 8);
    CHECK(graph.Output(0).data[(9 * 8 + 7) * 3] == 0.0f);  // the padding corner
    CHECK(graph.Output(0).data[0] == x[0]);
    CHECK(MaxAbsDiff(bn1, graph.Output(1).data) < 1e-5);
    CHECK(MaxAbsDiff(relu2, graph.Output(2).data) < 1e-5);
    CHECK(MaxAbsDiff(add, graph.Output(3).data) < 1e-5);
  }
}

TEST_CASE("backbone: the forward reports each operation, and a callback that throws abandons only that pass",
          "[backbone]") {
  const auto m = dinemo::test::MakeTinyModel();
  const auto path = m.Write(dinemo::test::ScratchDir("backbone_tiny_progress"));
  const auto model = dinemo::backbone::ReadTfjsLayersModel(path);
  const int H = 9, W = 7;
  const auto x = Random(static_cast<std::size_t>(H) * W * 3, 5);
  dinemo::backbone::CnnGraph graph(model, {"add"});
  const int n = static_cast<int>(graph.NumOps());
  REQUIRE(n == 5);
  graph.Forward(x.data(), H, W);
  const auto y = graph.Output(0);
  const std::vector<float> first(y.data, y.data + static_cast<std::ptrdiff_t>(y.height) * y.width * y.channels);

  std::vector<std::pair<int, int>> calls;
  graph.Forward(x.data(), H, W, 1, [&](int done, int total) { calls.emplace_back(done, total); });
  std::vector<std::pair<int, int>> want;
  for (int i = 0; i <= n; ++i) want.emplace_back(i, n);
  CHECK(calls == want);
  CHECK(MaxAbsDiff(first, graph.Output(0).data) == 0.0);  // the callback changes nothing

  // Abandoned after the second op, on a zero input: the next pass is computed afresh.
  const std::vector<float> zeros(x.size(), 0.0f);
  CHECK_THROWS_WITH(graph.Forward(zeros.data(), H, W, 1,
                                  [](int done, int) {
                                    if (done == 2) throw dinemo::Error("stop");
                                  }),
                    "stop");
  graph.Forward(x.data(), H, W);
  CHECK(MaxAbsDiff(first, graph.Output(0).data) == 0.0);

  // The extractor hands its on_layer to every forward.
  dinemo::backbone::TfjsCnnOptions o;
  o.model_path = path;
  o.layers = {"add"};
  int count = 0;
  o.on_layer = [&](int done, int total) {
    CHECK(total == n);
    CHECK(done == count);
    ++count;
  };
  dinemo::backbone::TfjsCnnExtractor e(o);
  const std::vector<std::uint8_t> pixels(8 * 6 * 3, 100);
  (void)e.Extract({pixels, 8, 6});
  CHECK(count == n + 1);
}

TEST_CASE("backbone: SHA-256 and float16 conversion", "[backbone]") {
  const auto hex = [](const std::string& s) {
    dinemo::backbone::Sha256 h;
    h.Update({reinterpret_cast<const std::uint8_t*>(s.data()), s.size()});
    return h.HexDigest();
  };
  CHECK(hex("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  CHECK(hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  CHECK(hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq") ==
        "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  dinemo::backbone::Sha256 split;  // the same bytes in uneven pieces
  const std::string s(1000, 'a');
  for (std::size_t i = 0; i < s.size(); i += 77) {
    const std::size_t n = std::min<std::size_t>(77, s.size() - i);
    split.Update({reinterpret_cast<const std::uint8_t*>(s.data() + i), n});
  }
  CHECK(split.HexDigest() == hex(s));

  using dinemo::backbone::HalfToFloat;
  CHECK(HalfToFloat(0x3c00) == 1.0f);
  CHECK(HalfToFloat(0xc000) == -2.0f);
  CHECK(HalfToFloat(0x7bff) == 65504.0f);
  CHECK(HalfToFloat(0x0001) == std::ldexp(1.0f, -24));
  CHECK(HalfToFloat(0x03ff) == std::ldexp(1023.0f, -24));
  CHECK(HalfToFloat(0x8000) == 0.0f);
  CHECK(std::isinf(HalfToFloat(0x7c00)));
  CHECK(std::isnan(HalfToFloat(0x7e00)));
}
