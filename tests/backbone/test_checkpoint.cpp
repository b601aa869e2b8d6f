// The .pth and .safetensors readers against files torch writes at test time
// (tests/oracles/torch_checkpoints.py): exact values, refusals, and seeded mutations.
#include <catch2/catch.hpp>

#include <unistd.h>

#include <string>
#include <zip.h>

#include <fstream>
#include <random>
#include <sstream>

#include "dinemo/backbone/checkpoint.hpp"
#include "dinemo/core/error.hpp"
#include "torch_oracle.hpp"

namespace fs = std::filesystem;
using dinemo::backbone::CheckpointTensor;
using dinemo::backbone::TensorDict;

namespace {

/// The oracle's files, written once per process: ctest runs the test cases as concurrent
/// processes, so each writes its own folder (a shared one was removed under another's reads).
const fs::path& OracleDir() {
  static const fs::path dir = [] {
    const fs::path d = dinemo::test::ScratchDir("checkpoints-" + std::to_string(::getpid()));
    dinemo::test::RunOracle("torch_checkpoints.py", dinemo::test::Quoted(d));
    return d;
  }();
  return dir;
}

struct Expected {
  std::string name, dtype;
  std::vector<std::int64_t> shape;
};

std::vector<Expected> Manifest() {
  std::ifstream in(OracleDir() / "expect" / "manifest.txt");
  REQUIRE(in.good());
  std::vector<Expected> out;
  for (std::string line; std::getline(in, line);) {
    std::istringstream ss(line);
    Expected e;
    ss >> e.name >> e.dtype;
    for (std::int64_t d; ss >> d;) e.shape.push_back(d);
    out.push_back(e);
  }
  return out;
}

void CheckTensor(const TensorDict& dict, const Expected& e) {
  INFO("tensor " << e.name);
  const auto it = dict.find(e.name);
  REQUIRE(it != dict.end());
  const CheckpointTensor& t = it->second;
  CHECK(t.dtype == e.dtype);
  CHECK(t.shape == e.shape);
  const auto want = dinemo::test::ReadF32(OracleDir() / "expect" / (e.name + ".f32"));
  REQUIRE(t.values.size() == want.size());
  for (std::size_t i = 0; i < want.size(); ++i) {
    INFO("element " << i);
    CHECK(std::memcmp(&t.values[i], &want[i], 4) == 0);  // exact, bit for bit
  }
}

std::string RefusalOf(const std::string& file) {
  try {
    (void)dinemo::backbone::ReadCheckpoint((OracleDir() / file).string());
  } catch (const dinemo::Error& e) {
    return e.what();
  }
  return "(read without an error)";
}

/// The entries of a zip file in memory.
std::vector<std::pair<std::string, std::vector<std::uint8_t>>> Unzip(const fs::path& path) {
  int err = 0;
  zip_t* z = zip_open(path.c_str(), ZIP_RDONLY, &err);
  REQUIRE(z != nullptr);
  std::vector<std::pair<std::string, std::vector<std::uint8_t>>> out;
  for (zip_int64_t i = 0; i < zip_get_num_entries(z, 0); ++i) {
    zip_stat_t st;
    REQUIRE(zip_stat_index(z, static_cast<zip_uint64_t>(i), 0, &st) == 0);
    std::vector<std::uint8_t> data(st.size);
    zip_file_t* f = zip_fopen_index(z, static_cast<zip_uint64_t>(i), 0);
    REQUIRE(f != nullptr);
    REQUIRE(zip_fread(f, data.data(), data.size()) == static_cast<zip_int64_t>(data.size()));
    zip_fclose(f);
    out.emplace_back(st.name, std::move(data));
  }
  zip_discard(z);
  return out;
}

/// A stored (uncompressed) zip of `entries`, in memory.
std::vector<std::uint8_t> Zip(const std::vector<std::pair<std::string, std::vector<std::uint8_t>>>& entries) {
  zip_error_t err;
  zip_error_init(&err);
  zip_source_t* src = zip_source_buffer_create(nullptr, 0, 0, &err);
  REQUIRE(src != nullptr);
  zip_source_keep(src);
  zip_t* z = zip_open_from_source(src, ZIP_TRUNCATE, &err);
  REQUIRE(z != nullptr);
  for (const auto& [name, data] : entries) {
    zip_source_t* s = zip_source_buffer(z, data.data(), data.size(), 0);
    const zip_int64_t i = zip_file_add(z, name.c_str(), s, ZIP_FL_OVERWRITE);
    REQUIRE(i >= 0);
    REQUIRE(zip_set_file_compression(z, static_cast<zip_uint64_t>(i), ZIP_CM_STORE, 0) == 0);
  }
  REQUIRE(zip_close(z) == 0);
  REQUIRE(zip_source_open(src) == 0);
  REQUIRE(zip_source_seek(src, 0, SEEK_END) == 0);
  const zip_int64_t size = zip_source_tell(src);
  REQUIRE(zip_source_seek(src, 0, SEEK_SET) == 0);
  std::vector<std::uint8_t> out(static_cast<std::size_t>(size));
  REQUIRE(zip_source_read(src, out.data(), out.size()) == size);
  zip_source_close(src);
  zip_source_free(src);
  zip_error_fini(&err);
  return out;
}

/// A seeded mutation: byte flips, a truncation, inserted bytes or an overwritten 4-byte word.
std::vector<std::uint8_t> Mutate(std::vector<std::uint8_t> b, std::mt19937& rng) {
  const auto at = [&](std::size_t n) { return std::uniform_int_distribution<std::size_t>(0, n)(rng); };
  switch (rng() % 4) {
    case 0:
      for (int k = 1 + static_cast<int>(rng() % 8); k > 0 && !b.empty(); --k) b[at(b.size() - 1)] ^= 1u << (rng() % 8);
      break;
    case 1: b.resize(at(b.size())); break;
    case 2: {
      std::vector<std::uint8_t> ins(1 + rng() % 16);
      for (auto& x : ins) x = static_cast<std::uint8_t>(rng());
      b.insert(b.begin() + static_cast<std::ptrdiff_t>(at(b.size())), ins.begin(), ins.end());
      break;
    }
    default:
      if (b.size() >= 4) {
        const std::uint32_t words[] = {0u, 0xffffffffu, 0x7fffffffu, 0x80000000u, static_cast<std::uint32_t>(rng())};
        std::memcpy(&b[at(b.size() - 4)], &words[rng() % 5], 4);
      }
  }
  return b;
}

/// Every mutation is read or refused with dinemo::Error (anything else fails the test).
template <typename ReadFn>
void Fuzz(const std::string& what, const std::vector<std::uint8_t>& valid, int n, std::uint32_t seed, ReadFn&& read) {
  std::mt19937 rng(seed);
  int refused = 0;
  for (int i = 0; i < n; ++i) {
    const auto bytes = Mutate(valid, rng);
    try {
      (void)read(bytes);
    } catch (const dinemo::Error&) {
      ++refused;
    }
  }
  std::cerr << what << ": " << n << " mutations, " << n - refused << " read, " << refused << " refused\n";
  CHECK(refused > 0);
}

std::string Nested(int depth) {
  std::string s;
  for (int i = 0; i < depth; ++i) s += '[';
  for (int i = 0; i < depth; ++i) s += ']';
  return s;
}

}  // namespace

TEST_CASE("ReadTorchCheckpoint reads torch.save state dicts exactly", "[backbone][checkpoint][oracle]") {
  if (!dinemo::test::HaveTorch("the .pth reader test")) return;
  const TensorDict dict = dinemo::backbone::ReadCheckpoint((OracleDir() / "sd.pth").string());
  const auto manifest = Manifest();
  CHECK(dict.size() == manifest.size());
  for (const auto& e : manifest) CheckTensor(dict, e);
  // The same bytes from memory.
  const auto bytes = dinemo::test::ReadBytes(OracleDir() / "sd.pth");
  const TensorDict again = dinemo::backbone::ReadTorchCheckpointBytes(bytes, "sd.pth");
  REQUIRE(again.size() == dict.size());
  for (const auto& [name, t] : dict) CHECK(again.at(name).values == t.values);
}

TEST_CASE("ReadSafetensors reads F32, F16 and BF16 exactly", "[backbone][checkpoint][oracle]") {
  if (!dinemo::test::HaveTorch("the .safetensors reader test")) return;
  const TensorDict dict = dinemo::backbone::ReadCheckpoint((OracleDir() / "sd.safetensors").string());
  CHECK(dict.size() == 4);
  for (const auto& e : Manifest())
    if (e.name == "w" || e.name == "half" || e.name == "bf16" || e.name == "empty") CheckTensor(dict, e);
}

TEST_CASE("ReadTorchCheckpoint refuses legacy, malicious and inconsistent files", "[backbone][checkpoint][oracle]") {
  if (!dinemo::test::HaveTorch("the .pth refusal test")) return;
  const std::pair<const char*, const char*> cases[] = {
      {"legacy.pth", "legacy torch.save file"},
      {"evil_os.pth", "global 'os system' is refused"},
      {"evil_eval.pth", "global 'builtins eval' is refused"},
      {"evil_offset.pth", "reach element 6 of a storage of 4"},
      {"evil_stride.pth", "reach element 4 of a storage of 4"},
      {"evil_shape.pth", "elements (the limit)"},
      {"evil_storage.pth", "of 4611686018427387904 elements"},
      {"evil_truncated.pth", "has 12 bytes, expected 16"},
      {"evil_missing.pth", "archive/data/7 is missing"},
  };
  for (const auto& [file, message] : cases) {
    INFO(file);
    const std::string what = RefusalOf(file);
    INFO(what);
    CHECK(what.find((OracleDir() / file).string()) == 0);  // names the file
    CHECK(what.find(message) != std::string::npos);
  }
}

TEST_CASE("ReadSafetensors refuses malformed headers", "[backbone][checkpoint]") {
  const auto make = [](const std::string& header, std::size_t data_bytes) {
    const std::uint64_t n = header.size();
    std::vector<std::uint8_t> b(8 + header.size() + data_bytes, 0);
    for (int k = 0; k < 8; ++k) b[static_cast<std::size_t>(k)] = static_cast<std::uint8_t>(n >> (8 * k));
    std::copy(header.begin(), header.end(), b.begin() + 8);
    return b;
  };
  const auto refusal = [](const std::vector<std::uint8_t>& b) -> std::string {
    try {
      (void)dinemo::backbone::ReadSafetensorsBytes(b, "x.safetensors");
    } catch (const dinemo::Error& e) {
      return e.what();
    }
    return "(read without an error)";
  };
  CHECK(refusal(make(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", 8)) == "(read without an error)");
  CHECK_THAT(refusal(make(R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", 4)),
             Catch::Contains("tensor 'a': data_offsets [0, 8] are outside the data (4 bytes)"));
  CHECK_THAT(refusal(make(R"({"a":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", 8)),
             Catch::Contains("the shape and dtype need 12"));
  CHECK_THAT(refusal(make(R"({"a":{"dtype":"C64","shape":[1],"data_offsets":[0,8]}})", 8)),
             Catch::Contains("dtype 'C64' is not read"));
  CHECK_THAT(refusal(make(R"({"a":{"dtype":"F32","shape":[-1],"data_offsets":[0,8]}})", 8)),
             Catch::Contains("is not a non-negative integer"));
  CHECK_THAT(refusal(make(R"({"a":{"dtype":"F32","shape":[4294967296,4294967296],"data_offsets":[0,8]}})", 8)),
             Catch::Contains("elements (the limit)"));
  CHECK_THAT(refusal(make(Nested(100), 0)), Catch::Contains("nested deeper than"));
  CHECK_THAT(refusal(make("{not json", 0)), Catch::Contains("not valid JSON"));
  auto huge = make("{}", 0);
  huge[7] = 0x7f;
  CHECK_THAT(refusal(huge), Catch::Contains("header length"));
}

TEST_CASE("checkpoint readers survive 1000 seeded mutations each", "[backbone][checkpoint][fuzz]") {
  if (!dinemo::test::HaveTorch("the checkpoint fuzz test")) return;
  const auto pth = dinemo::test::ReadBytes(OracleDir() / "sd.pth");
  Fuzz(".pth bytes", pth, 1000, 1u,
       [](const std::vector<std::uint8_t>& b) { return dinemo::backbone::ReadTorchCheckpointBytes(b, "m.pth"); });
  // The zip's CRC refuses most changes to its members, so the pickle is also mutated alone and
  // zipped again with the original storages.
  auto entries = Unzip(OracleDir() / "sd.pth");
  const auto pkl = dinemo::test::ReadBytes(OracleDir() / "sd.pkl");
  REQUIRE(entries.front().first == "sd/data.pkl");
  REQUIRE(entries.front().second == pkl);
  Fuzz("data.pkl", pkl, 1000, 2u, [&](const std::vector<std::uint8_t>& b) {
    auto e = entries;
    e.front().second = b;
    return dinemo::backbone::ReadTorchCheckpointBytes(Zip(e), "m.pth");
  });
  const auto st = dinemo::test::ReadBytes(OracleDir() / "sd.safetensors");
  Fuzz(".safetensors bytes", st, 1000, 3u,
       [](const std::vector<std::uint8_t>& b) { return dinemo::backbone::ReadSafetensorsBytes(b, "m.safetensors"); });
}
