// Compile-fail probe for the FeatureExtractor concept (built by concept_fail.cmake, not by the
// test executables). With DINEMO_GOOD_EXTRACTOR the type satisfies the concept and the TU must
// compile; without it, `Stride()` is missing and the compiler must reject the call with a
// diagnostic that names the concept.
#include "dinemo/features/feature_extractor.hpp"

struct NotAnExtractor {
  dinemo::FeatureMap<float> Extract(const dinemo::ImageViewU8&) { return {}; }
#ifdef DINEMO_GOOD_EXTRACTOR
  int Stride() const { return 8; }
#endif
  int Dim() const { return 16; }
};

template <dinemo::FeatureExtractor E>
int StrideOf(const E& e) {
  return e.Stride();
}

int main() {
  NotAnExtractor e;
  return StrideOf(e) == 8 ? 0 : 1;
}
