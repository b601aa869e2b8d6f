// Neural-mesh glTF / GLB (LoadNeuralMesh, and ReadMeshFile, which takes the neural-mesh or the plain
// path by what the input holds of extras.dinemo): m.glb when the input starts with the GLB magic,
// m.gltf otherwise; after a line "--8<--", m.bin.
#include "dinemo/io/neural_mesh_io.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const auto parts = fuzz::SplitParts(fuzz::AsText(data, size));
  const bool glb = parts[0].substr(0, 4) == "glTF";
  const auto path = fuzz::WriteScratch(glb ? "m.glb" : "m.gltf", parts[0]);
  fuzz::WriteParts(parts, 1, {"m.bin"});
  fuzz::Refusable([&] { (void)io::LoadNeuralMesh(path); });
  fuzz::Refusable([&] { (void)io::ReadMeshFile(path); });
  return 0;
}
