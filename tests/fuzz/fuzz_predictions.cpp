// predictions.jsonl: ParsePrediction of the whole input as one line and ReadPredictions.
#include "dinemo/io/predictions_io.hpp"
#include "fuzz_support.hpp"

DINEMO_FUZZ_TARGET {
  using namespace dinemo;
  const auto text = fuzz::AsText(data, size);
  fuzz::Refusable([&] { (void)io::ParsePrediction(text, "fuzz:1"); });
  const auto path = fuzz::WriteScratch("predictions.jsonl", text);
  fuzz::Refusable([&] { (void)io::ReadPredictions(path); });
  return 0;
}
