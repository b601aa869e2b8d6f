// OBJ meshes with their material library and texture: the input is m.obj, then (after a line
// "--8<--") m.mtl, then tex.png; ReadObj and ReadTexturedObj read them.
#include "dinemo/io/mesh_io.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const auto parts = fuzz::SplitParts(fuzz::AsText(data, size));
  const auto path = fuzz::WriteScratch("m.obj", parts[0]);
  fuzz::WriteParts(parts, 1, {"m.mtl", "tex.png"});
  fuzz::Refusable([&] { (void)io::ReadObj(path); });
  fuzz::Refusable([&] { (void)io::ReadTexturedObj(path); });
  return 0;
}
