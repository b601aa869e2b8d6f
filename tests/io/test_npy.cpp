#include <catch2/catch.hpp>

#include <cmath>

#include "dinemo/io/npy.hpp"
#include "io_test_support.hpp"

namespace fs = std::filesystem;
using namespace dinemo::io;

namespace {

const std::vector<std::pair<std::string, std::vector<std::size_t>>> kShapes = {
    {"s0", {}}, {"s1", {7}}, {"s2", {3, 5}}, {"s3", {2, 3, 4}}};

// The oracle's value(dtype, shape) in C order, computed here independently.
template <typename T>
std::vector<T> Expected(const std::string& tag, std::size_t n) {
  std::vector<T> v(n);
  for (std::size_t k = 0; k < n; ++k) {
    const double kk = static_cast<double>(k);
    if (tag[0] == 'f') v[k] = static_cast<T>((kk - 3.25) * 0.1 + 1.0 / 3.0);
    else if (tag == "u1") v[k] = static_cast<T>((k * 37) % 256);
    else if (tag == "u2") v[k] = static_cast<T>((k * 4099) % 65536);
    else v[k] = static_cast<T>((static_cast<std::int64_t>(k) - static_cast<std::int64_t>(n / 2)) * 1000003);
  }
  return v;
}

std::size_t Count(const std::vector<std::size_t>& s) {
  std::size_t n = 1;
  for (auto d : s) n *= d;
  return n;
}

template <typename T>
void CheckDtype(const fs::path& dir, const std::string& tag) {
  for (const auto& [sname, shape] : kShapes) {
    for (const char* prefix : {"c_", "f_", "v2_"}) {
      const auto p = dir / dinemo::test::Cat(prefix, tag, "_", sname, ".npy");
      INFO(p.string());
      std::vector<std::size_t> got_shape;
      const auto v = ReadNpyAs<T>(p, &got_shape);
      CHECK(got_shape == shape);
      CHECK(v == Expected<T>(tag, Count(shape)));  // exact: same float rounding as numpy's astype
    }
    // Written by dinemo, checked by numpy below.
    const auto values = Expected<T>(tag, Count(shape));
    WriteNpy<T>(dir / dinemo::test::Cat("cpp_", tag, "_", sname, ".npy"), std::span<const T>(values), shape);
  }
}

}  // namespace

TEST_CASE("npy: files written by numpy read exactly; files dinemo writes load in numpy", "[io][npy][oracle]") {
  if (!dinemo::test::HavePython()) return;
  const auto dir = dinemo::test::ScratchDir("npy_oracle");
  const auto w = dinemo::test::RunPython("npy_oracle.py", "write " + dinemo::test::Quote(dir.string()));
  INFO(w.output);
  REQUIRE(w.status == 0);

  CheckDtype<float>(dir, "f4");
  CheckDtype<double>(dir, "f8");
  CheckDtype<std::int32_t>(dir, "i4");
  CheckDtype<std::uint8_t>(dir, "u1");
  CheckDtype<std::int64_t>(dir, "i8");
  CheckDtype<std::uint16_t>(dir, "u2");

  // Raw access keeps the stored order.
  const NpyArray f = ReadNpy(dir / "f_f8_s2.npy");
  CHECK(f.fortran_order);
  CHECK(f.dtype == "<f8");
  CHECK(f.shape == std::vector<std::size_t>{3, 5});
  const NpyArray v2 = ReadNpy(dir / "v2_i4_s3.npy");
  CHECK(v2.NumElements() == 24);

  // Lossless widening and float64 -> float32 rounding.
  const auto as_double = ReadNpyAs<double>(dir / "c_i4_s2.npy");
  CHECK(as_double == Expected<double>("i4", 15));
  const auto rounded = ReadNpyAs<float>(dir / "c_f8_s1.npy");
  CHECK(rounded == Expected<float>("f8", 7));
  const auto u1_as_i32 = ReadNpyAs<std::int32_t>(dir / "c_u1_s1.npy");
  CHECK(u1_as_i32 == Expected<std::int32_t>("u1", 7));
  // Conversions that would change values are refused.
  CHECK_THROWS_WITH(ReadNpyAs<std::uint8_t>(dir / "c_i4_s2.npy"), Catch::Contains("exactly"));
  CHECK_THROWS_WITH(ReadNpyAs<std::int32_t>(dir / "c_f4_s1.npy"), Catch::Contains("exactly"));
  CHECK_THROWS_WITH(ReadNpyAs<double>(dir / "big_i8.npy"), Catch::Contains("exactly"));
  CHECK(ReadNpyAs<std::int64_t>(dir / "big_i8.npy") == std::vector<std::int64_t>{(std::int64_t(1) << 60) + 1});
  CHECK_THROWS_WITH(ReadNpy(dir / "be_f4.npy"), Catch::Contains("be_f4.npy") && Catch::Contains("dtype"));
  CHECK(NpyString(ReadNpy(dir / "str.npy")) == "n02958343_2202");

  // Feature maps in the three layouts give the same map.
  const auto hwd = ReadFeatureMapNpy(dir / "fm_hwd.npy");
  const auto expect = Expected<float>("f4", 60);
  REQUIRE(hwd.height() == 4);
  REQUIRE(hwd.width() == 5);
  REQUIRE(hwd.dim() == 3);
  CHECK(std::equal(expect.begin(), expect.end(), hwd.data()));
  for (const auto& [file, cf] : std::vector<std::pair<const char*, bool>>{
           {"fm_bhwd.npy", false}, {"fm_dhw.npy", true}, {"fm_bdhw_f8.npy", true}}) {
    INFO(file);
    const auto m = ReadFeatureMapNpy(dir / file, cf);
    CHECK(m.height() == 4);
    CHECK(m.width() == 5);
    CHECK(std::equal(expect.begin(), expect.end(), m.data(), m.data() + 60));
  }
  CHECK_THROWS_WITH(ReadFeatureMapNpy(dir / "c_f4_s2.npy"), Catch::Contains("dimensions"));
  WriteFeatureMapNpy(dir / "cpp_featuremap.npy", hwd);

  const auto c = dinemo::test::RunPython("npy_oracle.py", "check " + dinemo::test::Quote(dir.string()));
  INFO(c.output);
  CHECK(c.status == 0);
}

TEST_CASE("npy: round trip in memory and malformed headers", "[io][npy]") {
  NpyArray a;
  a.dtype = "<i4";
  a.shape = {2, 2};
  a.data.resize(16);
  for (std::size_t i = 0; i < 16; ++i) a.data[i] = std::byte(i);
  const std::string bytes = SerializeNpy(a);
  CHECK((bytes.size() - 16) % 64 == 0);  // numpy aligns the data start to 64 bytes
  const auto span = std::span(reinterpret_cast<const std::byte*>(bytes.data()), bytes.size());
  const NpyArray b = ParseNpy(span, "mem");
  CHECK(b.data == a.data);
  CHECK(b.shape == a.shape);
  CHECK_THROWS_WITH(ParseNpy(span.first(span.size() - 1), "mem"), Catch::Contains("truncated"));
  CHECK_THROWS_WITH(ParseNpy(span.first(9), "mem"), Catch::Contains("too short"));
  std::string bad = bytes;
  bad.replace(bad.find("'descr'"), 7, "'dtype'");
  CHECK_THROWS_WITH(ParseNpy(std::span(reinterpret_cast<const std::byte*>(bad.data()), bad.size()), "mem"),
                    Catch::Contains("header"));
  std::string huge = bytes;
  huge.replace(huge.find("(2, 2)"), 6, "(9999999999, 9999999999, 9999999999)");
  CHECK_THROWS_AS(ParseNpy(std::span(reinterpret_cast<const std::byte*>(huge.data()), huge.size()), "mem"),
                  dinemo::Error);
}
