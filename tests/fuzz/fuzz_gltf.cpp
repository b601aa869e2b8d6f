// glTF 2.0 / GLB meshes (ReadGltf, ReadTexturedGltf): the input is m.glb when it starts with the
// GLB magic, m.gltf otherwise; after a line "--8<--" come m.bin and m.png, the side-car files a
// .gltf may name.
#include "dinemo/io/mesh_io.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const auto parts = fuzz::SplitParts(fuzz::AsText(data, size));
  const bool glb = parts[0].substr(0, 4) == "glTF";
  const auto path = fuzz::WriteScratch(glb ? "m.glb" : "m.gltf", parts[0]);
  fuzz::WriteParts(parts, 1, {"m.bin", "m.png"});
  fuzz::Refusable([&] { (void)io::ReadGltf(path); });
  fuzz::Refusable([&] { (void)io::ReadTexturedGltf(path); });
  return 0;
}
