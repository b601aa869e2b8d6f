// SHA-256 through OpenSSL's EVP interface, streamed in 1 MiB blocks.
#include "dinemo/io/file_digest.hpp"

#include <openssl/evp.h>

#include <array>
#include <fstream>
#include <memory>
#include <vector>

#include "dinemo/core/error.hpp"

namespace dinemo::io {

namespace {

// Runs `feed(update)` on a fresh SHA-256 context and returns the hex digest; errors name `source`.
template <typename Feed>
std::string Digest(const std::string& source, Feed&& feed) {
  const std::unique_ptr<EVP_MD_CTX, void (*)(EVP_MD_CTX*)> ctx(EVP_MD_CTX_new(), EVP_MD_CTX_free);
  DINEMO_CHECK(ctx && EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) == 1, source,
               ": cannot start a SHA-256 digest");
  feed([&](const void* data, std::size_t n) {
    if (n > 0) DINEMO_CHECK(EVP_DigestUpdate(ctx.get(), data, n) == 1, source, ": digest failed");
  });
  std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
  unsigned int len = 0;
  DINEMO_CHECK(EVP_DigestFinal_ex(ctx.get(), md.data(), &len) == 1 && len == 32, source, ": digest failed");
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < len; ++i) {
    out += kHex[md[i] >> 4];
    out += kHex[md[i] & 15];
  }
  return out;
}

}  // namespace

std::string Sha256File(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  DINEMO_CHECK(in.good() && std::filesystem::is_regular_file(path), path.string(), ": cannot open for reading");
  return Digest(path.string(), [&](const auto& update) {
    std::vector<char> block(std::size_t(1) << 20);
    while (in) {
      in.read(block.data(), static_cast<std::streamsize>(block.size()));
      update(block.data(), static_cast<std::size_t>(in.gcount()));
    }
    DINEMO_CHECK(in.eof(), path.string(), ": read error");
  });
}

std::string Sha256Bytes(std::string_view bytes) {
  return Digest("Sha256Bytes", [&](const auto& update) { update(bytes.data(), bytes.size()); });
}

}  // namespace dinemo::io
