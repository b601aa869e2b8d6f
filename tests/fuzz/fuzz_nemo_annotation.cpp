// NeMo annotations: ReadNemoAnnotationNpz when the input is a zip, ReadNemoAnnotationJson
// otherwise.
#include "dinemo/io/annotation_io.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const auto text = fuzz::AsText(data, size);
  if (text.substr(0, 2) == "PK") {
    const auto path = fuzz::WriteScratch("a.npz", text);
    fuzz::Refusable([&] { (void)io::ReadNemoAnnotationNpz(path); });
  } else {
    const auto path = fuzz::WriteScratch("a.json", text);
    fuzz::Refusable([&] { (void)io::ReadNemoAnnotationJson(path); });
  }
  return 0;
}
