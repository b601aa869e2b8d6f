// Writes and reads back an OFF and a neural-mesh GLB through the installed dinemo::io.
#include <dinemo/io.hpp>

#include <cstdio>
#include <filesystem>

int main(int argc, char** argv) {
  const std::filesystem::path dir = argc > 1 ? argv[1] : ".";
  dinemo::NeuralMesh<float> nm;
  nm.mesh.vertices.resize(3, 3);
  nm.mesh.vertices << 0, 0, 0, 1, 0, 0, 0, 1, 0;
  nm.mesh.faces.resize(1, 3);
  nm.mesh.faces << 0, 1, 2;
  nm.vertex_features = Eigen::MatrixXf::Ones(3, 2).eval();
  nm.Normalize();
  nm.category = "tri";
  dinemo::io::SaveNeuralMesh(dir / "tri.glb", nm);
  const auto back = dinemo::io::LoadNeuralMesh(dir / "tri.glb");
  dinemo::io::WriteOff(dir / "tri.off", nm.mesh.Cast<double>());
  const auto off = dinemo::io::ReadOff(dir / "tri.off");
  const bool ok = back.category == "tri" && back.vertex_features == nm.vertex_features && off.NumFaces() == 1;
  std::printf("io consumer: %s\n", ok ? "ok" : "MISMATCH");
  return ok ? 0 : 1;
}
