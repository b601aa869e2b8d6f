#pragma once
/// \file
/// DINOv2 (Oquab et al. 2023) ViT forward, native: the official architecture read from the
/// official checkpoint (`.pth` or `.safetensors`, checkpoint.hpp), as scripts/export_dinov2_onnx.py
/// implements it in PyTorch — patch 14 (its convolution as one GEMM), class token, optional
/// register tokens, the positional table resized as the official `interpolate_pos_encoding`
/// (bicubic, A = −0.75, scale factor (h0 + 0.1)/M, no antialiasing for plain models; output size
/// (h0, w0) with antialiasing for register models), pre-norm blocks (LayerNorm eps 1e-6,
/// attention scaled by head_dim^−½, LayerScale, the FFN with exact erf GELU, or ViT-g's SwiGLU)
/// and the final norm.
///
/// `Dinov2Extractor` satisfies FeatureExtractor: image H×W×3 → (H/14)×(W/14)×D patch tokens, or
/// the final-norm tokens of several blocks concatenated (as `get_intermediate_layers(norm=True)`).
/// docs/backbones.md says when to use it.

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

#include "dinemo/backbone/checkpoint.hpp"
#include "dinemo/backbone/feature_pca.hpp"
#include "dinemo/backbone/forward_progress.hpp"
#include "dinemo/core/feature_map.hpp"
#include "dinemo/core/image.hpp"
#include "dinemo/features/feature_extractor.hpp"

namespace dinemo::backbone {

/// The architecture, read off the state dict's shapes.
struct VitConfig {
  int patch = 14;
  int embed_dim = 0;   ///< D
  int depth = 0;       ///< blocks
  int heads = 0;       ///< D / heads is the head dimension
  int mlp_hidden = 0;  ///< the FFN's hidden width (fc1's outputs: 4·D; SwiGLU: half of w12's outputs)
  bool swiglu = false; ///< ViT-g's FFN: w3(silu(x1) ⊙ x2) with (x1, x2) the halves of w12(x)
  int registers = 0;   ///< register tokens (0 for the plain models)
  int pos_side = 0;    ///< M: the positional table covers M×M patches (37 for the official ones)
};

/// Progress of one forward pass, per block (total: the blocks the pass runs; ForwardProgress).
using Dinov2Progress = ForwardProgress;

/// A DINOv2 ViT with its weights. Forward() reuses the buffers of the previous call (one thread
/// at a time calls it; `threads` workers of the library's pool run inside one call).
class Dinov2Model {
 public:
  /// From a state dict with the official key names (`patch_embed.proj.weight`, `cls_token`,
  /// `pos_embed`, `register_tokens`, `blocks.<i>.{norm1, attn.qkv, attn.proj, ls1, norm2,
  /// mlp.fc1, mlp.fc2, ls2}.*`, `norm.*`; `mask_token` is ignored), possibly under one common
  /// prefix such as `teacher.backbone.`. `heads` = 0 takes D / 64, the head width of every
  /// official DINOv2. Throws dinemo::Error naming `source` and the tensor when one is missing,
  /// has the wrong shape, is not part of the architecture, or is not finite.
  Dinov2Model(TensorDict state_dict, int heads, const std::string& source);
  ~Dinov2Model();
  Dinov2Model(Dinov2Model&&) noexcept;
  Dinov2Model& operator=(Dinov2Model&&) noexcept;

  [[nodiscard]] const VitConfig& config() const;
  /// Hex SHA-256 of the weights as used (each tensor's name without the prefix, shape and float
  /// values, in the architecture's order): the same for a `.pth` and a `.safetensors` of the same
  /// weights.
  [[nodiscard]] const std::string& WeightsSha256() const;

  /// `input` (3, H, W) normalised, H and W positive multiples of 14 → `out` (H/14 · W/14) ×
  /// (D · |blocks|) row-major: per patch (row-major over the patch grid), the final norm of the
  /// patch tokens after each block in `blocks` (0-based, any order), concatenated in that order.
  /// Throws dinemo::Error for other sizes (or more than 16384 tokens), blocks or buffer lengths.
  /// `progress`, when set, reports each block (Dinov2Progress).
  void Forward(std::span<const float> input, int height, int width, std::span<const int> blocks, int threads,
               std::span<float> out, const Dinov2Progress& progress = {});

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct Dinov2Options {
  /// The checkpoint: `*.safetensors` or a torch.save `.pth` (e.g. dinov2_vits14_pretrain.pth).
  std::string checkpoint_path;
  /// Attention heads; 0 = embed_dim / 64 (every official DINOv2 model).
  int heads = 0;
  /// Blocks whose final-norm patch tokens are the features, concatenated in this order (0-based;
  /// −1 is the last). Empty = the last block only, i.e. the model's output.
  std::vector<int> blocks;
  /// ImageNet statistics on [0, 1] RGB, as DINOv2 was trained.
  std::array<float, 3> mean{0.485f, 0.456f, 0.406f};
  std::array<float, 3> std{0.229f, 0.224f, 0.225f};
  /// L2-normalise every pixel's feature (what the likelihood expects; the ONNX extractor's
  /// default). With several blocks, each block's part is normalised first, so each weighs the same.
  bool normalize = true;
  /// Threads of one Extract: 1 = the calling thread, 0 = one per core.
  int threads = 1;
  /// Optional projection to fewer dimensions, applied to the features as they are without it
  /// (normalised or not, per `normalize`); the projected pixels are normalised again when
  /// `normalize`. Fit it with FitFeaturePca on Extract outputs of an extractor without `pca`.
  std::shared_ptr<const FeaturePca> pca;
  /// Optional: the progress of every Extract's forward pass (Dinov2Progress), e.g. a progress
  /// bar for a large image. Not part of Identity().
  Dinov2Progress on_block;

  /// Throws dinemo::Error naming the field when an option is out of range.
  void Check() const;
};

class Dinov2Extractor {
 public:
  /// Reads the checkpoint and checks it against the architecture (Dinov2Model), and the blocks
  /// against its depth. Throws dinemo::Error naming the file and the tensor or option.
  explicit Dinov2Extractor(Dinov2Options options);
  /// The same with weights already read (options.checkpoint_path is not used); `source` names
  /// them in errors and in Identity().
  Dinov2Extractor(TensorDict state_dict, const std::string& source, Dinov2Options options);

  /// image H×W×3 → floor(H/14) × floor(W/14) × Dim(), stride 14. The last H mod 14 rows and W mod
  /// 14 columns are dropped (an image whose sides are multiples of 14 is used whole, never
  /// resized); feature pixel (r, c) is the patch of image pixels [14r, 14r + 14) × [14c, 14c + 14).
  /// Throws dinemo::Error when the buffer is not H×W×3 or a side is shorter than 14.
  [[nodiscard]] FeatureMap<float> Extract(const ImageViewU8& image);

  [[nodiscard]] int Stride() const { return 14; }
  /// embed_dim × the number of blocks, or the PCA's output dimension.
  [[nodiscard]] int Dim() const { return dim_; }
  /// "dinov2:<file name without extension>@<first 16 hex digits of WeightsSha256()>:
  /// input=multiple:stride=14:dim=<Dim()>:embed=<D>:depth=<n>:heads=<h>:registers=<r>:
  /// blocks=<a>,<b>:norm=<0|1>[:pca=<D_out>@<first 16 hex digits of FeaturePca::Sha256()>]" —
  /// what a trained neural mesh stores so that it is only used with the same features (a `.pth`
  /// and a `.safetensors` of the same weights and name agree).
  [[nodiscard]] const std::string& Identity() const { return identity_; }
  /// Identity() without the PCA part: the features a FeaturePca for this extractor is fitted on.
  [[nodiscard]] const std::string& UnprojectedIdentity() const { return unprojected_identity_; }
  /// Projects the features onto `pca` from now on (null: no projection), as if it had been
  /// options.pca at construction; Dim() and Identity() follow. Throws dinemo::Error when its
  /// input dimension is not the blocks' (the extractor is then unchanged).
  void SetPca(std::shared_ptr<const FeaturePca> pca);
  [[nodiscard]] const Dinov2Options& options() const { return options_; }
  [[nodiscard]] const VitConfig& config() const { return model_.config(); }

  /// The network input Extract builds from `image`: (3, h·14, w·14) normalised, channel-first.
  [[nodiscard]] std::vector<float> NetworkInput(const ImageViewU8& image, int* height, int* width) const;

 private:
  void Init(const std::string& source);
  void FillInput(const ImageViewU8& image, std::vector<float>& in, int* height, int* width) const;

  Dinov2Options options_;
  Dinov2Model model_;
  std::vector<int> blocks_;  ///< resolved to 0-based, in request order
  int dim_ = 0;
  std::string source_;
  std::string unprojected_identity_;
  std::string identity_;
  std::vector<float> input_;
};

static_assert(FeatureExtractor<Dinov2Extractor>);

}  // namespace dinemo::backbone
