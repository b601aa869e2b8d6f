#pragma once
// Minimal .npy reader/writer for the ONNX tests (little-endian float32 / uint8, C order), so the
// tests do not depend on dinemo::io. Throws dinemo::Error on anything else.

#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "dinemo/core/error.hpp"

namespace dinemo::test {

template <typename T>
struct NpyArray {
  std::vector<int> shape;
  std::vector<T> data;
};

template <typename T>
NpyArray<T> ReadNpy(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  DINEMO_CHECK(in.good(), path.string(), ": cannot open");
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  DINEMO_CHECK(bytes.size() >= 10 && bytes.compare(0, 6, "\x93NUMPY") == 0, path.string(), ": not .npy");
  const int major = static_cast<unsigned char>(bytes[6]);
  std::size_t hlen = 0, hstart = 0;
  if (major == 1) {
    hlen = static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
    hstart = 10;
  } else {
    std::uint32_t v = 0;
    std::memcpy(&v, bytes.data() + 8, 4);
    hlen = v;
    hstart = 12;
  }
  const std::string header = bytes.substr(hstart, hlen);
  const char* want = std::is_same_v<T, float> ? "<f4" : "|u1";
  DINEMO_CHECK(header.find(want) != std::string::npos, path.string(), ": dtype is not ", want, ": ",
               header);
  DINEMO_CHECK(header.find("'fortran_order': False") != std::string::npos, path.string(),
               ": Fortran order");
  // No std::regex: GCC 12 warns inside <regex> (-Wmaybe-uninitialized) under the sanitizer build.
  const auto open = header.find("'shape': (");
  const auto close = open == std::string::npos ? open : header.find(')', open);
  DINEMO_CHECK(close != std::string::npos, path.string(), ": no shape in ", header);
  NpyArray<T> a;
  std::stringstream ss(header.substr(open + 10, close - open - 10));
  std::string tok;
  std::size_t n = 1;
  while (std::getline(ss, tok, ','))
    if (tok.find_first_not_of(' ') != std::string::npos) {
      a.shape.push_back(std::stoi(tok));
      n *= static_cast<std::size_t>(a.shape.back());
    }
  DINEMO_CHECK(bytes.size() - hstart - hlen == n * sizeof(T), path.string(), ": size mismatch");
  a.data.resize(n);
  std::memcpy(a.data.data(), bytes.data() + hstart + hlen, n * sizeof(T));
  return a;
}

inline void WriteNpyF32(const std::filesystem::path& path, const std::vector<int>& shape,
                        const std::vector<float>& data) {
  std::string dims;
  for (int s : shape) dims += std::to_string(s) + ", ";
  std::string header = "{'descr': '<f4', 'fortran_order': False, 'shape': (" + dims + "), }";
  while ((10 + header.size() + 1) % 64) header += ' ';
  header += '\n';
  std::ofstream out(path, std::ios::binary);
  out.write("\x93NUMPY\x01\x00", 8);
  const char len[2] = {static_cast<char>(header.size() & 0xff), static_cast<char>(header.size() >> 8)};
  out.write(len, 2);
  out.write(header.data(), static_cast<std::streamsize>(header.size()));
  out.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size() * 4));
  DINEMO_CHECK(out.good(), path.string(), ": write failed");
}

}  // namespace dinemo::test
