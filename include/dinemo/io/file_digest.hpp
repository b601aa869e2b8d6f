#pragma once
/// \file
/// SHA-256 digests of files (OpenSSL's libcrypto): how a backbone's identity names its model file.

#include <filesystem>
#include <string>
#include <string_view>

namespace dinemo::io {

/// The SHA-256 of the file's bytes as 64 lowercase hex digits. Throws dinemo::Error naming the
/// file when it cannot be read.
[[nodiscard]] std::string Sha256File(const std::filesystem::path& path);

/// The SHA-256 of `bytes`, as Sha256File.
[[nodiscard]] std::string Sha256Bytes(std::string_view bytes);

}  // namespace dinemo::io
