// PASCAL3D+ annotation .mat files (ReadPascal3DMat, through matio).
#include "dinemo/io/annotation_io.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const auto path = fuzz::WriteScratch("a.mat", fuzz::AsText(data, size));
  fuzz::Refusable([&] { (void)io::ReadPascal3DMat(path); });
  return 0;
}
