// PNG/JPEG via stb_image / stb_image_write (implementations in third_party_gltf_stb.cpp).
#include "dinemo/io/image_io.hpp"

#include <stb_image.h>
#include <stb_image_resize.h>
#include <stb_image_write.h>

#include <climits>
#include <cstring>
#include <memory>
#include <optional>
#include <string>
#include <utility>

#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/limits.hpp"

namespace dinemo::io {
namespace fs = std::filesystem;

namespace {
// 8192 x 8192: decoded before any resize, so a small file cannot ask for gigabytes.

// True when the bytes are what stb_image takes for a JPEG: FF, any further FF fill bytes, D8.
bool LooksLikeJpeg(const unsigned char* d, std::size_t n) {
  std::size_t soi = 1;
  while (soi < n && d[soi] == 0xFF) ++soi;
  return n >= 4 && d[0] == 0xFF && soi < n && d[soi] == 0xD8;
}

// Debian's stb_image (2022) writes past its 257-entry Huffman size list when a JPEG DHT table
// declares more than 256 codes (fixed upstream later); such tables are invalid JPEG. Every
// FF C4 (DHT) marker in the file is checked the way stb reads it (tables until the segment
// length is used up, reads past the end of the file giving 0), so no segment walk that stb might
// do differently can reach a bad table. FF C4 never occurs inside entropy-coded data.
bool JpegHuffmanTablesValid(const unsigned char* d, std::size_t n) {
  if (!LooksLikeJpeg(d, n)) return true;  // not a JPEG: nothing to check
  auto get = [&](std::size_t i) -> unsigned { return i < n ? d[i] : 0u; };
  for (std::size_t p = 2; p + 1 < n; ++p) {
    if (d[p] != 0xFF || d[p + 1] != 0xC4) continue;
    std::size_t q = p + 2;
    long remaining = static_cast<long>((get(q) << 8) | get(q + 1)) - 2;
    q += 2;
    while (remaining > 0 && q < n + 17) {
      long codes = 0;
      for (std::size_t i = 1; i <= 16; ++i) codes += get(q + i);
      if (codes > 256) return false;
      q += 17 + static_cast<std::size_t>(codes);
      remaining -= 17 + codes;
    }
  }
  return true;
}

// Every 8×8 luma block of a JPEG stb_image decodes (Huffman-coded, baseline or progressive) takes
// at least one bit of entropy-coded data (its DC code), so n bytes hold at most 512·n pixels.
// stb_image decodes a truncated file to the declared size from padding, which for a few hundred
// bytes declaring tens of megapixels takes seconds.
constexpr long long kMaxJpegPixelsPerByte = 512;

constexpr unsigned char kPngSignature[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1A, '\n'};

// stb_image allocates a PNG chunk's declared length before reading it, so a small file could make
// it allocate gigabytes. Every chunk up to IEND must fit in the file, and the first IDAT must hold
// data; returns the first problem, or "" when there is none or the bytes are not a PNG.
std::string PngChunkProblem(const unsigned char* d, std::size_t n) {
  if (n < 8 || std::memcmp(d, kPngSignature, 8) != 0) return {};
  bool have_data = false;
  for (std::size_t p = 8; p + 8 <= n;) {
    const std::size_t length = (std::size_t{d[p]} << 24) | (std::size_t{d[p + 1]} << 16) |
                               (std::size_t{d[p + 2]} << 8) | std::size_t{d[p + 3]};
    const std::string type(reinterpret_cast<const char*>(d + p + 4), 4);
    const std::size_t remain = n - p - 8;
    if (length > remain)
      return "truncated PNG (chunk '" + type + "' at byte " + std::to_string(p) + " declares " +
             std::to_string(length) + " bytes, " + std::to_string(remain) + " remain)";
    // Legal, written by no encoder, and stb_image copies it into a buffer it has not allocated.
    if (type == "IDAT" && length == 0 && !have_data)
      return "corrupt PNG (chunk 'IDAT' at byte " + std::to_string(p) + " is empty and no image data precedes it)";
    if (type == "IDAT") have_data = true;
    if (type == "IEND") break;
    p += 12 + length;  // length, type, data, CRC
  }
  return {};
}

// The width and height in a PNG's IHDR chunk, or none when the bytes are no PNG or too short.
std::optional<std::pair<std::uint64_t, std::uint64_t>> PngHeaderSize(const unsigned char* d, std::size_t n) {
  if (n < 24 || std::memcmp(d, kPngSignature, 8) != 0 || std::memcmp(d + 12, "IHDR", 4) != 0) return std::nullopt;
  const auto be32 = [d](std::size_t p) {
    return (std::uint64_t{d[p]} << 24) | (std::uint64_t{d[p + 1]} << 16) | (std::uint64_t{d[p + 2]} << 8) |
           std::uint64_t{d[p + 3]};
  };
  return std::pair{be32(16), be32(20)};
}

void AppendToString(void* context, void* data, int size) {
  static_cast<std::string*>(context)->append(static_cast<const char*>(data),
                                             static_cast<std::size_t>(size));
}
}  // namespace

Image DecodeImage(std::span<const std::byte> bytes, int desired_channels, const std::string& source) {
  DINEMO_CHECK(desired_channels >= 0 && desired_channels <= 4, source,
               ": desired_channels must be 0..4, got ", desired_channels);
  DINEMO_CHECK(!bytes.empty() && bytes.size() <= static_cast<std::size_t>(INT_MAX), source,
               ": empty or oversized image file");
  const auto* data = reinterpret_cast<const stbi_uc*>(bytes.data());
  const int len = static_cast<int>(bytes.size());
  DINEMO_CHECK(JpegHuffmanTablesValid(data, bytes.size()), source,
               ": corrupt JPEG (a Huffman table declares more than 256 codes)");
  const std::string png_problem = PngChunkProblem(data, bytes.size());
  DINEMO_CHECK(png_problem.empty(), source, ": ", png_problem);
  const std::uint64_t max_pixels = CurrentInputLimits().image_pixels;
  // stb_image refuses a PNG of more than 2^30 bytes of pixels as "unknown image type": its
  // header's size is checked here first, so that the message names the size and the limit.
  if (const auto png = PngHeaderSize(data, bytes.size()))
    DINEMO_CHECK(png->first > 0 && png->second > 0 && png->first * png->second <= max_pixels, source, ": image size ",
                 png->first, "x", png->second, " is out of range (the limit image_pixels is ", max_pixels, ")");
  int w = 0, h = 0, c = 0;
  DINEMO_CHECK(stbi_info_from_memory(data, len, &w, &h, &c) == 1, source,
               ": not a decodable image (", stbi_failure_reason(), ")");
  DINEMO_CHECK(w > 0 && h > 0 && static_cast<std::uint64_t>(w) * static_cast<std::uint64_t>(h) <= max_pixels, source,
               ": image size ", w, "x", h, " is out of range (the limit image_pixels is ", max_pixels, ")");
  DINEMO_CHECK(!LooksLikeJpeg(data, bytes.size()) ||
                   static_cast<long long>(w) * h <= kMaxJpegPixelsPerByte * static_cast<long long>(bytes.size()),
               source, ": corrupt or truncated JPEG (", w, "x", h, " pixels cannot be coded in its ", bytes.size(),
               " bytes)");
  const std::unique_ptr<stbi_uc, void (*)(void*)> pixels(
      stbi_load_from_memory(data, len, &w, &h, &c, desired_channels), stbi_image_free);
  DINEMO_CHECK(pixels != nullptr, source, ": cannot decode the image (", stbi_failure_reason(), ")");
  Image img;
  img.width = w;
  img.height = h;
  img.channels = desired_channels > 0 ? desired_channels : c;
  img.pixels.assign(pixels.get(),
                    pixels.get() + static_cast<std::size_t>(w) * h * static_cast<std::size_t>(img.channels));
  img.Check(source);
  return img;
}

Image ReadImage(const fs::path& path, int desired_channels) {
  const auto bytes = ReadFileBytes(path);
  return DecodeImage(bytes, desired_channels, path.string());
}

Image ResizeImage(const Image& image, int width, int height) {
  image.Check("ResizeImage");
  DINEMO_CHECK(width >= 1 && height >= 1 && width <= (1 << 16) && height <= (1 << 16),
               "ResizeImage: target size must be in 1..65536, got ", width, "x", height);
  Image out;
  out.width = width;
  out.height = height;
  out.channels = image.channels;
  out.pixels.resize(static_cast<std::size_t>(width) * height * static_cast<std::size_t>(image.channels));
  DINEMO_CHECK(stbir_resize_uint8(image.pixels.data(), image.width, image.height, 0, out.pixels.data(), width,
                                  height, 0, image.channels) == 1,
               "ResizeImage: stb_image_resize failed for ", image.width, "x", image.height, " -> ", width, "x",
               height);
  return out;
}

void WritePng(const fs::path& path, const Image& image) {
  image.Check(path.string());
  std::string out;
  const int ok = stbi_write_png_to_func(&AppendToString, &out, image.width, image.height,
                                        image.channels, image.pixels.data(),
                                        image.width * image.channels);
  DINEMO_CHECK(ok != 0, path.string(), ": PNG encoding failed");
  WriteFileAtomic(path, out);
}

void WriteJpeg(const fs::path& path, const Image& image, int quality) {
  image.Check(path.string());
  DINEMO_CHECK(quality >= 1 && quality <= 100, path.string(), ": JPEG quality must be 1..100, got ",
               quality);
  std::string out;
  const int ok = stbi_write_jpg_to_func(&AppendToString, &out, image.width, image.height,
                                        image.channels, image.pixels.data(), quality);
  DINEMO_CHECK(ok != 0, path.string(), ": JPEG encoding failed");
  WriteFileAtomic(path, out);
}

}  // namespace dinemo::io
