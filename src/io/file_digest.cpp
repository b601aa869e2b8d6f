// SHA-256 through OpenSSL's EVP interface, streamed in 1 MiB blocks.
#include "dinemo/io/file_digest.hpp"

#include <openssl/evp.h>

#include <array>
#include <fstream>
#include <memory>
#include <vector>

#include "dinemo/core/error.hpp"

namespace dinemo::io {

std::string Sha256File(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  DINEMO_CHECK(in.good() && std::filesystem::is_regular_file(path), path.string(), ": cannot open for reading");
  const std::unique_ptr<EVP_MD_CTX, void (*)(EVP_MD_CTX*)> ctx(EVP_MD_CTX_new(), EVP_MD_CTX_free);
  DINEMO_CHECK(ctx && EVP_DigestInit_ex(ctx.get(), EVP_sha256(), nullptr) == 1, path.string(),
               ": cannot start a SHA-256 digest");
  std::vector<char> block(std::size_t(1) << 20);
  while (in) {
    in.read(block.data(), static_cast<std::streamsize>(block.size()));
    const auto got = static_cast<std::size_t>(in.gcount());
    if (got > 0) DINEMO_CHECK(EVP_DigestUpdate(ctx.get(), block.data(), got) == 1, path.string(), ": digest failed");
  }
  DINEMO_CHECK(in.eof(), path.string(), ": read error");
  std::array<unsigned char, EVP_MAX_MD_SIZE> md{};
  unsigned int len = 0;
  DINEMO_CHECK(EVP_DigestFinal_ex(ctx.get(), md.data(), &len) == 1 && len == 32, path.string(), ": digest failed");
  static constexpr char kHex[] = "0123456789abcdef";
  std::string out;
  for (unsigned int i = 0; i < len; ++i) {
    out += kHex[md[i] >> 4];
    out += kHex[md[i] & 15];
  }
  return out;
}

}  // namespace dinemo::io
