// OFF meshes (ReadOff, ReadTexturedOff) from untrusted bytes.
#include "dinemo/io/mesh_io.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const auto path = fuzz::WriteScratch("m.off", fuzz::AsText(data, size));
  fuzz::Refusable([&] { (void)io::ReadOff(path); });
  fuzz::Refusable([&] { (void)io::ReadTexturedOff(path); });
  return 0;
}
