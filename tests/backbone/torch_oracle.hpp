#pragma once
// Shared by the native-ViT and checkpoint tests: running a torch oracle script at test time, and
// raw little-endian files.

#include <catch2/catch.hpp>

#include <cstdint>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
#include <string>
#include <vector>

#include "test_support.hpp"

namespace dinemo::test {

/// True when the Debian python imports torch; otherwise a loud skip naming `what`.
inline bool HaveTorch(const std::string& what) {
  static const bool have = std::system((Python() + " -c 'import torch' >/dev/null 2>&1").c_str()) == 0;
  if (!have) {
    std::cerr << "\n*** SKIPPED: " << Python() << " cannot import torch (python3-torch, scripts/deps.sh); " << what
              << " did not run ***\n";
    WARN("SKIPPED: no torch");
  }
  return have;
}

/// `p` in single quotes, for a shell command line.
inline std::string Quoted(const std::filesystem::path& p) {
  std::string s(1, '\'');
  s += p.string();
  s += '\'';
  return s;
}

/// Runs tests/oracles/<script> with `args` under the Debian python; a failed run fails the test.
inline void RunOracle(const std::string& script, const std::string& args) {
  const std::string cmd =
      Python() + " '" + (SourceDir() / "tests" / "oracles" / script).string() + "' " + args;
  INFO(cmd);
  REQUIRE(std::system(cmd.c_str()) == 0);
}

inline std::vector<std::uint8_t> ReadBytes(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  REQUIRE(in.good());
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

inline std::vector<float> ReadF32(const std::filesystem::path& p) {
  const auto b = ReadBytes(p);
  REQUIRE(b.size() % 4 == 0);
  std::vector<float> v(b.size() / 4);
  if (!v.empty()) std::memcpy(v.data(), b.data(), b.size());
  return v;
}

}  // namespace dinemo::test
