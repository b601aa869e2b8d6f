#pragma once
/// \file
/// AnyExtractor: a FeatureExtractor chosen at run time (a CLI flag, a config file), holding any
/// extractor that satisfies the concept together with the identity string that a trained neural
/// mesh records (NeuralMesh::backbone), so that estimation with other features can be refused.

#include <functional>
#include <memory>
#include <string>
#include <utility>

#include "dinemo/core/error.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/core/image.hpp"
#include "dinemo/features/feature_extractor.hpp"

namespace dinemo {

class AnyExtractor {
 public:
  /// Takes ownership of `extractor`. `identity` names the backbone and everything that changes
  /// its features (model file digest, input size, layers, stride, dimension).
  template <FeatureExtractor E>
  AnyExtractor(std::shared_ptr<E> extractor, std::string identity) : identity_(std::move(identity)) {
    DINEMO_CHECK(extractor != nullptr, "AnyExtractor: no extractor");
    DINEMO_CHECK(!identity_.empty(), "AnyExtractor: the identity is empty");
    extract_ = [extractor](const ImageViewU8& image) { return extractor->Extract(image); };
    stride_ = [extractor] { return static_cast<int>(extractor->Stride()); };
    dim_ = [extractor] { return static_cast<int>(extractor->Dim()); };
  }

  [[nodiscard]] FeatureMap<float> Extract(const ImageViewU8& image) { return extract_(image); }
  [[nodiscard]] int Stride() const { return stride_(); }
  [[nodiscard]] int Dim() const { return dim_(); }
  [[nodiscard]] const std::string& Identity() const { return identity_; }

 private:
  std::string identity_;
  std::function<FeatureMap<float>(const ImageViewU8&)> extract_;
  std::function<int()> stride_, dim_;
};

static_assert(FeatureExtractor<AnyExtractor>);

/// Throws dinemo::Error naming both when a neural mesh trained on `recorded` features meets the
/// extractor `current`, unless `allow` (an explicit override for experiments). A mesh that
/// recorded nothing (empty) passes: files written before identities were recorded.
inline void CheckBackboneMatch(const std::string& recorded, const std::string& current, bool allow,
                               const std::string& source) {
  if (recorded.empty() || recorded == current || allow) return;
  Fail(source, ": the neural mesh was trained on backbone '", recorded, "' but the features come from '", current,
       "'; pass the same --backbone (or --allow-backbone-mismatch to compare them anyway)");
}

}  // namespace dinemo
