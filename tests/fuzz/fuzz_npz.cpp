// .npz archives (ReadNpz) and every member's float conversion.
#include "dinemo/io/npy.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const auto path = fuzz::WriteScratch("a.npz", fuzz::AsText(data, size));
  fuzz::Refusable([&] {
    for (const auto& member : io::ReadNpz(path))
      fuzz::Refusable([&] { (void)io::NpyAs<double>(member.second, member.first); });
  });
  return 0;
}
