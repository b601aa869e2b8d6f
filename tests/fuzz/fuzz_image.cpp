// PNG / JPEG (and stb's other formats): DecodeImage with the file's channels and as RGB, and
// ReadImage from a file.
#include "dinemo/io/image_io.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
  fuzz::Refusable([&] { (void)io::DecodeImage(bytes, 0, "fuzz image"); });
  fuzz::Refusable([&] { (void)io::DecodeImage(bytes, 3, "fuzz image"); });
  const auto path = fuzz::WriteScratch("i.png", fuzz::AsText(data, size));
  fuzz::Refusable([&] { (void)io::ReadImage(path, 1); });
  return 0;
}
