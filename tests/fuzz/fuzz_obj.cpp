// OBJ meshes with their material library and texture: the input is m.obj, then (after a line
// "--8<--") m.mtl, then tex.png; ReadObj and ReadTexturedObj read them.
#include "dinemo/io/mesh_io.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const auto parts = fuzz::SplitParts(fuzz::AsText(data, size));
  const auto path = fuzz::WriteScratch("m.obj", parts[0]);
  const char* const side[] = {"m.mtl", "tex.png"};
  for (std::size_t i = 0; i < 2; ++i) {
    if (i + 1 < parts.size()) (void)fuzz::WriteScratch(side[i], parts[i + 1]);
    else fuzz::RemoveScratch(side[i]);
  }
  fuzz::Refusable([&] { (void)io::ReadObj(path); });
  fuzz::Refusable([&] { (void)io::ReadTexturedObj(path); });
  return 0;
}
