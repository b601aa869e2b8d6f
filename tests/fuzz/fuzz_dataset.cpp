// annotations.jsonl: the file reader (ReadDatasetAnnotations) and ParseDatasetRecord of the
// whole input as one line.
#include "dinemo/io/dataset_io.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const auto text = fuzz::AsText(data, size);
  fuzz::Refusable([&] { (void)io::ParseDatasetRecord(text, "fuzz:1"); });
  const auto path = fuzz::WriteScratch("annotations.jsonl", text);
  fuzz::Refusable([&] { (void)io::ReadDatasetAnnotations(path); });
  return 0;
}
