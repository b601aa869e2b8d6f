// SHA-256 through OpenSSL's EVP interface (the same library as io::Sha256File).
#include "dinemo/backbone/sha256.hpp"

#include <openssl/evp.h>

#include <array>

#include "dinemo/core/error.hpp"

namespace dinemo::backbone {

struct Sha256::Impl {
  EVP_MD_CTX* ctx = nullptr;
  bool finished = false;
  ~Impl() { EVP_MD_CTX_free(ctx); }
};

Sha256::Sha256() : impl_(std::make_unique<Impl>()) {
  impl_->ctx = EVP_MD_CTX_new();
  DINEMO_CHECK(impl_->ctx != nullptr && EVP_DigestInit_ex(impl_->ctx, EVP_sha256(), nullptr) == 1,
               "Sha256: cannot start a SHA-256 digest");
}
Sha256::~Sha256() = default;
Sha256::Sha256(Sha256&&) noexcept = default;
Sha256& Sha256::operator=(Sha256&&) noexcept = default;

void Sha256::Update(std::span<const std::uint8_t> bytes) {
  DINEMO_CHECK(!impl_->finished, "Sha256::Update after HexDigest");
  if (!bytes.empty())
    DINEMO_CHECK(EVP_DigestUpdate(impl_->ctx, bytes.data(), bytes.size()) == 1, "Sha256: digest failed");
}

std::string Sha256::HexDigest() {
  DINEMO_CHECK(!impl_->finished, "Sha256::HexDigest called twice");
  impl_->finished = true;
  std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
  unsigned int len = 0;
  DINEMO_CHECK(EVP_DigestFinal_ex(impl_->ctx, md.data(), &len) == 1 && len == 32, "Sha256: digest failed");
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < len; ++i) {
    out += kHex[md[i] >> 4];
    out += kHex[md[i] & 15];
  }
  return out;
}

}  // namespace dinemo::backbone
