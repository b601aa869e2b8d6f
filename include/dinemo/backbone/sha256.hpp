#pragma once
/// \file
/// SHA-256 (FIPS 180-4), for content identities of model files.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>

namespace dinemo::backbone {

/// Incremental SHA-256: Update() any number of times, then HexDigest() once.
class Sha256 {
 public:
  Sha256();
  void Update(std::span<const std::uint8_t> bytes);
  /// The digest as 64 lower-case hex digits; the object is finished afterwards.
  [[nodiscard]] std::string HexDigest();

 private:
  void Block(const std::uint8_t* p);
  std::array<std::uint32_t, 8> h_{};
  std::array<std::uint8_t, 64> buf_{};
  std::size_t buf_len_ = 0;
  std::uint64_t total_ = 0;
};

}  // namespace dinemo::backbone
