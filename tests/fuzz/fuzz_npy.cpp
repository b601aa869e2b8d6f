// .npy arrays: ParseNpy, every typed conversion, NpyString and ReadFeatureMapNpy (both layouts).
#include <cstdint>

#include "dinemo/io/npy.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
  fuzz::Refusable([&] {
    const io::NpyArray a = io::ParseNpy(bytes, "fuzz.npy");
    fuzz::Refusable([&] { (void)io::NpyAs<float>(a); });
    fuzz::Refusable([&] { (void)io::NpyAs<double>(a); });
    fuzz::Refusable([&] { (void)io::NpyAs<std::int32_t>(a); });
    fuzz::Refusable([&] { (void)io::NpyAs<std::uint8_t>(a); });
    fuzz::Refusable([&] { (void)io::NpyAs<std::int64_t>(a); });
    fuzz::Refusable([&] { (void)io::NpyAs<std::uint16_t>(a); });
    fuzz::Refusable([&] { (void)io::NpyString(a); });
  });
  const auto path = fuzz::WriteScratch("f.npy", fuzz::AsText(data, size));
  fuzz::Refusable([&] { (void)io::ReadFeatureMapNpy(path, false); });
  fuzz::Refusable([&] { (void)io::ReadFeatureMapNpy(path, true); });
  return 0;
}
