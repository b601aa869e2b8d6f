// A user-defined feature extractor: anything with Extract(ImageViewU8) -> FeatureMap<float>,
// Stride() and Dim() satisfies dinemo::FeatureExtractor and plugs into the generic library code.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <vector>

#include "dinemo/features.hpp"

// Mean colour and mean luma gradient of each 4×4 cell: D = 5, stride 4, unit rows.
struct MeanColourExtractor {
  static constexpr int Stride() { return 4; }
  static constexpr int Dim() { return 5; }
  dinemo::FeatureMap<float> Extract(const dinemo::ImageViewU8& im) {
    dinemo::FeatureMap<float> fm(im.height / 4, im.width / 4, Dim(), Stride());
    const auto luma = [&](int r, int c) {
      const std::uint8_t* p = im.At(r, c);
      return (0.299f * p[0] + 0.587f * p[1] + 0.114f * p[2]) / 255.0f;
    };
    for (int r = 0; r < fm.height() * 4; ++r)
      for (int c = 0; c < fm.width() * 4; ++c) {
        float* f = fm.data() + ((r / 4) * fm.width() + c / 4) * Dim();
        for (int k = 0; k < 3; ++k) f[k] += im.At(r, c)[k] / 255.0f;
        f[3] += luma(r, c + (c + 1 < im.width)) - luma(r, c - (c > 0));
        f[4] += luma(r + (r + 1 < im.height), c) - luma(r - (r > 0), c);
      }
    fm.Normalize();
    return fm;
  }
};
static_assert(dinemo::FeatureExtractor<MeanColourExtractor>);
// ---- end of the extractor; below, code generic over any extractor ----

template <dinemo::FeatureExtractor E>
bool Describe(const char* name, E& extractor, const dinemo::ImageViewU8& image) {
  const dinemo::FeatureMap<float> fm = extractor.Extract(image);
  bool unit = fm.stride() == extractor.Stride() && fm.dim() == extractor.Dim();
  for (std::size_t p = 0; p < fm.NumPixels(); ++p) {
    double n2 = 0;
    for (int k = 0; k < fm.dim(); ++k) n2 += double(fm.data()[p * fm.dim() + k]) * fm.data()[p * fm.dim() + k];
    unit = unit && std::abs(n2 - 1.0) < 1e-4;
  }
  std::printf("%-12s stride %2d  D %3d  map %dx%d  unit rows: %s\n", name, extractor.Stride(),
              extractor.Dim(), fm.height(), fm.width(), unit ? "yes" : "NO");
  return unit;
}

int main() {
  const int h = 64, w = 96;
  std::vector<std::uint8_t> px(h * w * 3);
  for (int r = 0; r < h; ++r)
    for (int c = 0; c < w; ++c)
      for (int k = 0; k < 3; ++k) px[(r * w + c) * 3 + k] = static_cast<std::uint8_t>((r * 3 + c * 2 + k * 70) % 256);
  const dinemo::ImageViewU8 image{px, h, w};
  MeanColourExtractor mine;
  dinemo::ClassicalExtractor builtin;
  const bool ok = Describe("custom", mine, image) && Describe("classical", builtin, image);
  return ok ? 0 : 1;
}
