#pragma once
/// \file
/// Incremental SHA-256 (OpenSSL's libcrypto), for content identities of model files.

#include <cstdint>
#include <memory>
#include <span>
#include <string>

namespace dinemo::backbone {

/// Incremental SHA-256: Update() any number of times, then HexDigest() once.
class Sha256 {
 public:
  Sha256();
  ~Sha256();
  Sha256(Sha256&&) noexcept;
  Sha256& operator=(Sha256&&) noexcept;
  void Update(std::span<const std::uint8_t> bytes);
  /// The digest as 64 lower-case hex digits; the object is finished afterwards.
  [[nodiscard]] std::string HexDigest();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace dinemo::backbone
