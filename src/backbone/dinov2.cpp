// DINOv2 ViT forward (include/dinemo/backbone/dinov2.hpp). The reference is the PyTorch module of
// scripts/export_dinov2_onnx.py; tests/backbone/test_dinov2.cpp compares against it.
#include "dinemo/backbone/dinov2.hpp"

#include <Eigen/Core>
#include <unsupported/Eigen/SpecialFunctions>  // the vectorised erf of Eigen arrays

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <set>
#include <sstream>

#include "gemm_avx512.hpp"
#include "parallel.hpp"
#include "dinemo/backbone/gemm.hpp"
#include "dinemo/backbone/sha256.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/thread_pool.hpp"

namespace dinemo::backbone {
namespace {

constexpr int kPatch = 14;
constexpr int kPatchLen = 3 * kPatch * kPatch;  // one patch's pixels, in the conv weight's (c, ky, kx) order
constexpr double kLnEps = 1e-6;
constexpr int kMaxTokens = 16384;
constexpr int kQueryBlock = 128;  // query rows per attention block (128 × N scores in L2 for N ≲ 2000)

std::string ShapeText(const std::vector<std::int64_t>& s) {
  std::ostringstream os;
  os << "(";
  for (std::size_t i = 0; i < s.size(); ++i) os << (i ? ", " : "") << s[i];
  os << (s.size() == 1 ? ",)" : ")");
  return os.str();
}

/// Checked access to the state dict: each tensor is taken once, by its official name.
class StateDict {
 public:
  StateDict(TensorDict& sd, const std::string& source) : sd_(sd), source_(source) {
    std::vector<std::string> prefixes;
    for (const auto& [name, t] : sd)
      if (name.size() >= 9 && name.compare(name.size() - 9, 9, "cls_token") == 0 &&
          (name.size() == 9 || name[name.size() - 10] == '.'))
        prefixes.push_back(name.substr(0, name.size() - 9));
    DINEMO_CHECK(!prefixes.empty(), source, ": no tensor 'cls_token' (not a DINOv2 state dict)");
    if (prefixes.size() > 1) {
      std::ostringstream os;
      for (const auto& p : prefixes) os << " '" << p << "cls_token'";
      Fail(source, ": several class tokens (", os.str(), " ); keep one model's tensors");
    }
    prefix_ = prefixes.front();
  }

  CheckpointTensor* Find(const std::string& name) {
    const auto it = sd_.find(prefix_ + name);
    return it == sd_.end() ? nullptr : &it->second;
  }
  /// The values of tensor `name`, which must have exactly `shape` and be finite, moved out of the
  /// state dict and added to the weights' digest.
  std::vector<float> Take(const std::string& name, const std::vector<std::int64_t>& shape) {
    CheckpointTensor* t = Find(name);
    DINEMO_CHECK(t != nullptr, source_, ": tensor '", prefix_, name, "' is missing");
    DINEMO_CHECK(t->shape == shape, source_, ": tensor '", prefix_, name, "' has shape ", ShapeText(t->shape),
                 ", expected ", ShapeText(shape));
    for (const float v : t->values)
      DINEMO_CHECK(std::isfinite(v), source_, ": tensor '", prefix_, name, "' holds a non-finite value");
    used_.insert(name);
    sha_.Update({reinterpret_cast<const std::uint8_t*>(name.data()), name.size() + 1});
    sha_.Update({reinterpret_cast<const std::uint8_t*>(t->shape.data()), t->shape.size() * sizeof(std::int64_t)});
    sha_.Update({reinterpret_cast<const std::uint8_t*>(t->values.data()), t->values.size() * sizeof(float)});
    return std::move(t->values);
  }
  /// Every tensor under the prefix was taken (mask_token aside).
  void CheckAllUsed() const {
    for (const auto& [name, t] : sd_) {
      if (name.compare(0, prefix_.size(), prefix_) != 0) continue;
      const std::string rest = name.substr(prefix_.size());
      DINEMO_CHECK(used_.count(rest) || rest == "mask_token", source_, ": tensor '", name,
                   "' is not part of the DINOv2 ViT architecture (plain blocks with an MLP FFN; "
                   "docs/backbones.md)");
    }
  }
  /// SHA-256 over the tensors taken (name, shape, values), in the order taken.
  std::string Sha256Hex() { return sha_.HexDigest(); }
  const std::string& prefix() const { return prefix_; }

 private:
  TensorDict& sd_;
  std::string source_;
  std::string prefix_;
  std::set<std::string> used_;
  Sha256 sha_;
};

// A block or chunk index: 1 to 4 decimal digits.
bool IsIndex(const std::string& s) {
  return !s.empty() && s.size() <= 4 && s.find_first_not_of("0123456789") == std::string::npos;
}

/// DINOv2's training checkpoints (`block_chunks` > 0) hold block i as `<prefix>blocks.<c>.<i>.*`,
/// chunk c holding consecutive blocks (BlockChunk in the DINOv2 code; the hub checkpoints are
/// unchunked). Renames such tensors in place to `<prefix>blocks.<i>.*`, so both layouts load alike
/// and the weights' digest is the same. A mix of the two layouts, a block in two chunks, or chunks
/// out of block order is refused.
void UnchunkBlocks(TensorDict& sd, const std::string& prefix, const std::string& source) {
  const std::string head = prefix + "blocks.";
  struct Chunked {
    std::string name, tail;
    int chunk, index;
  };
  std::vector<Chunked> chunked;
  std::size_t plain = 0;
  for (const auto& [name, t] : sd) {
    if (name.compare(0, head.size(), head) != 0) continue;
    const std::string rest = name.substr(head.size());
    const auto d1 = rest.find('.');
    const auto d2 = d1 == std::string::npos ? d1 : rest.find('.', d1 + 1);
    if (d2 != std::string::npos && IsIndex(rest.substr(0, d1)) && IsIndex(rest.substr(d1 + 1, d2 - d1 - 1)))
      chunked.push_back({name, rest.substr(d2 + 1), std::stoi(rest.substr(0, d1)), std::stoi(rest.substr(d1 + 1, d2 - d1 - 1))});
    else
      ++plain;
  }
  if (chunked.empty()) return;
  DINEMO_CHECK(plain == 0, source, ": ", chunked.size(), " tensors of chunked blocks (blocks.<chunk>.<i>.*) beside ",
               plain, " of plain ones (blocks.<i>.*); keep one layout");
  std::map<int, int> chunk_of;  // block index -> chunk
  for (const Chunked& k : chunked) {
    const auto [it, fresh] = chunk_of.emplace(k.index, k.chunk);
    DINEMO_CHECK(fresh || it->second == k.chunk, source, ": block ", k.index, " is in chunk ", it->second,
                 " and in chunk ", k.chunk, " ('", k.name, "')");
  }
  int previous = -1;
  for (const auto& [i, c] : chunk_of) {
    DINEMO_CHECK(c >= previous, source, ": block ", i, " is in chunk ", c, ", before a block of chunk ", previous,
                 " (chunks hold consecutive blocks)");
    previous = c;
  }
  for (const Chunked& k : chunked) {
    auto node = sd.extract(k.name);
    node.key() = head + std::to_string(k.index) + "." + k.tail;
    const std::string renamed = node.key();
    DINEMO_CHECK(sd.insert(std::move(node)).inserted, source, ": tensor '", k.name, "' would be renamed '", renamed,
                 "', which the state dict already holds");
  }
}

struct Block {
  std::vector<float> n1w, n1b, qkvb, projb, ls1, n2w, n2b, fc1b, fc2b, ls2;
  PackedGemmB qkvw, projw, fc1w, fc2w;  // the linear layers' weights, packed once for the GEMM
};

/// 1-D resampling taps: output i = Σ_k weight[i][k] · input[index[i][k]].
struct Taps {
  std::vector<std::vector<int>> index;
  std::vector<std::vector<float>> weight;
};

/// torch's upsample_bicubic2d (align_corners=False, A = −0.75, borders clamped), the scale given
/// as the scale factor the caller passed (torch uses 1 / scale_factor, in float).
Taps BicubicTaps(int in, int out, double scale_factor) {
  constexpr float A = -0.75f;
  const auto c1 = [](float x) { return ((A + 2) * x - (A + 3)) * x * x + 1; };
  const auto c2 = [](float x) { return ((A * x - 5 * A) * x + 8 * A) * x - 4 * A; };
  const float scale = static_cast<float>(1.0 / scale_factor);
  Taps t;
  for (int i = 0; i < out; ++i) {
    const float real = scale * (static_cast<float>(i) + 0.5f) - 0.5f;
    const auto floor_index = static_cast<std::int64_t>(std::floor(real));
    const std::int64_t idx = std::min<std::int64_t>(floor_index, in - 1);
    const float lambda = std::min(std::max(real - static_cast<float>(idx), 0.0f), 1.0f);
    t.weight.push_back({c2(lambda + 1), c1(lambda), c1(1 - lambda), c2(2 - lambda)});
    std::vector<int> index;
    for (int j = 0; j < 4; ++j)
      index.push_back(static_cast<int>(std::clamp<std::int64_t>(idx - 1 + j, 0, in - 1)));
    t.index.push_back(index);
  }
  return t;
}

/// torch's _upsample_bicubic2d_aa (antialias=True, output size given; PIL's filter, a = −0.5,
/// stretched by the scale when downsampling, window clipped at the borders and renormalised).
Taps AntialiasTaps(int in, int out) {
  const auto filter = [](float x) {
    constexpr float a = -0.5f;
    x = std::abs(x);
    if (x < 1.0f) return ((a + 2.0f) * x - (a + 3.0f)) * x * x + 1.0f;
    if (x < 2.0f) return (((x - 5.0f) * x + 8.0f) * x - 4.0f) * a;
    return 0.0f;
  };
  const float scale = static_cast<float>(in) / static_cast<float>(out);
  const float support = scale >= 1.0f ? 2.0f * scale : 2.0f;
  const float invscale = scale >= 1.0f ? 1.0f / scale : 1.0f;
  Taps t;
  for (int i = 0; i < out; ++i) {
    const auto center = static_cast<float>(scale * (i + 0.5));
    const std::int64_t xmin = std::max<std::int64_t>(static_cast<std::int64_t>(center - support + 0.5), 0);
    const std::int64_t xsize = std::min<std::int64_t>(static_cast<std::int64_t>(center + support + 0.5), in) - xmin;
    std::vector<int> index;
    std::vector<float> w;
    float total = 0.0f;
    for (std::int64_t j = 0; j < xsize; ++j) {
      const float v = filter(static_cast<float>((static_cast<double>(j + xmin) - center + 0.5) * invscale));
      index.push_back(static_cast<int>(j + xmin));
      w.push_back(v);
      total += v;
    }
    if (total != 0.0f)
      for (auto& v : w) v /= total;
    t.index.push_back(index);
    t.weight.push_back(w);
  }
  return t;
}

/// `grid` (M, M, D) → (rows.size, cols.size, D), separable, accumulated in double.
std::vector<float> Resample(const float* grid, int m, int dim, const Taps& rows, const Taps& cols) {
  const std::size_t h = rows.index.size(), w = cols.index.size(), d = static_cast<std::size_t>(dim);
  std::vector<double> tmp(static_cast<std::size_t>(m) * w * d, 0.0);  // (M, w, D)
  for (int r = 0; r < m; ++r)
    for (std::size_t c = 0; c < w; ++c) {
      double* o = &tmp[(static_cast<std::size_t>(r) * w + c) * d];
      for (std::size_t k = 0; k < cols.index[c].size(); ++k) {
        const float* in = grid + (static_cast<std::size_t>(r) * m + cols.index[c][k]) * d;
        const double wk = cols.weight[c][k];
        for (std::size_t e = 0; e < d; ++e) o[e] += wk * in[e];
      }
    }
  std::vector<float> out(h * w * d);
  std::vector<double> acc(d);
  for (std::size_t r = 0; r < h; ++r)
    for (std::size_t c = 0; c < w; ++c) {
      std::fill(acc.begin(), acc.end(), 0.0);
      for (std::size_t k = 0; k < rows.index[r].size(); ++k) {
        const double* in = &tmp[(static_cast<std::size_t>(rows.index[r][k]) * w + c) * d];
        const double wk = rows.weight[r][k];
        for (std::size_t e = 0; e < d; ++e) acc[e] += wk * in[e];
      }
      for (std::size_t e = 0; e < d; ++e) out[(r * w + c) * d + e] = static_cast<float>(acc[e]);
    }
  return out;
}

/// y[i] = LayerNorm(x[i]) · w + b for rows [begin, end) (statistics in double).
void LayerNormRows(const float* x, int begin, int end, int dim, const float* w, const float* b, float* y,
                   std::size_t ldy) {
#if defined(DINEMO_BACKBONE_AVX512_GEMM)
  if (BackboneGemmKernel() == GemmKernel::kAvx512) {
    detail::LayerNormRowsAvx512(x, begin, end, dim, w, b, y, ldy, kLnEps);
    return;
  }
#endif
  for (int i = begin; i < end; ++i) {
    const float* xi = x + static_cast<std::size_t>(i) * dim;
    double mean = 0.0;
    for (int k = 0; k < dim; ++k) mean += xi[k];
    mean /= dim;
    double var = 0.0;
    for (int k = 0; k < dim; ++k) var += (xi[k] - mean) * (xi[k] - mean);
    var /= dim;
    const double rstd = 1.0 / std::sqrt(var + kLnEps);
    float* yi = y + static_cast<std::size_t>(i) * ldy;
    for (int k = 0; k < dim; ++k) yi[k] = static_cast<float>((xi[k] - mean) * rstd) * w[k] + b[k];
  }
}

enum class Epilogue { kBias, kGelu, kResidual };

}  // namespace

struct Dinov2Model::Impl {
  VitConfig cfg;
  std::string sha256;
  PackedGemmB patch_w;  // the patch embedding's convolution as a D × (3·14·14) GEMM weight
  std::vector<float> patch_b, cls, pos, reg, norm_w, norm_b;
  std::vector<Block> blocks;

  // Per-call buffers, kept from call to call.
  std::vector<float> patches, x, y, qkv, attn, tmp, hid, hid2, captured;  // hid2: SwiGLU's w12 outputs
  std::vector<int> slot;  // per block: its place in `captured`, or −1
  std::vector<std::vector<float>> scores;      // per attention worker: kQueryBlock × N
  std::vector<PackedGemmB> keys, values;       // per attention worker: the head's K and Vᵀ
  int pos_h = -1, pos_w = -1, pos_square = -1;
  std::vector<float> pos_grid;  // (h0·w0, D) for the last size

  /// out (rows × n) = in (rows × k) · Wᵀ + b, then the epilogue (GELU in place, or residual:
  /// x += ls ⊙ out), row blocks on `threads` workers.
  void Linear(const float* in, int rows, int k, const PackedGemmB& w, const std::vector<float>& b, int n,
              float* out, int threads, Epilogue epi, const std::vector<float>* ls = nullptr) {
    BackboneGemmABt(rows, in, k, w, out, n, threads);
    [[maybe_unused]] const bool avx512 = BackboneGemmKernel() == GemmKernel::kAvx512;
    detail::ForRows(rows, threads, [&](int begin, int end) {
      for (int i = begin; i < end; ++i) {
        float* o = out + static_cast<std::size_t>(i) * n;
        if (epi == Epilogue::kBias) {
          for (int j = 0; j < n; ++j) o[j] += b[j];
        } else if (epi == Epilogue::kGelu) {  // exact GELU: x/2 · (1 + erf(x/√2))
#if defined(DINEMO_BACKBONE_AVX512_GEMM)
          if (avx512) {
            detail::BiasGeluAvx512(o, b.data(), n);
            continue;
          }
#endif
          Eigen::Map<Eigen::ArrayXf> v(o, n);
          v += Eigen::Map<const Eigen::ArrayXf>(b.data(), n);
          v = 0.5f * v * (1.0f + (v * 0.70710678118654752f).erf());
        } else {
          float* xi = x.data() + static_cast<std::size_t>(i) * n;
          for (int j = 0; j < n; ++j) xi[j] += (*ls)[j] * (o[j] + b[j]);
        }
      }
    });
  }

  /// Multi-head self-attention of qkv into attn, one head at a time per worker. Each head packs
  /// its K and V once, then takes the queries in blocks of kQueryBlock rows: scores, softmax and
  /// the product with V stay in cache, and a worker holds kQueryBlock × N scores, not N × N.
  void Attention(int n_tokens, int threads) {
    const int dim = cfg.embed_dim, heads = cfg.heads, hd = dim / heads;
    const float scale = 1.0f / std::sqrt(static_cast<float>(hd));
    const int workers = std::max(1, std::min(threads, heads));
    scores.resize(static_cast<std::size_t>(workers));
    keys.resize(static_cast<std::size_t>(workers));
    values.resize(static_cast<std::size_t>(workers));
    const std::size_t nn = static_cast<std::size_t>(n_tokens);
    // Each worker's buffers sized here, not by its first head: heads go to the workers as they
    // free up, and a worker that gets none in one call would otherwise allocate in a later one.
    for (int wk = 0; wk < workers; ++wk) {
      scores[static_cast<std::size_t>(wk)].resize(static_cast<std::size_t>(std::min(kQueryBlock, n_tokens)) * nn);
      keys[static_cast<std::size_t>(wk)].ReserveFor(n_tokens, hd);
      values[static_cast<std::size_t>(wk)].ReserveFor(hd, n_tokens);
    }
    std::atomic<int> next_head{0};
    const auto run = [&](int worker) {
      auto& s = scores[static_cast<std::size_t>(worker)];
      PackedGemmB& k_packed = keys[static_cast<std::size_t>(worker)];
      PackedGemmB& v_packed = values[static_cast<std::size_t>(worker)];
      for (int h = next_head++; h < heads; h = next_head++) {
        const float* q = qkv.data() + static_cast<std::size_t>(h) * hd;
        k_packed.Assign(q + dim, n_tokens, hd, 3 * dim);                // scores = Q·Kᵀ: B = K (N × hd)
        v_packed.AssignTransposed(q + 2 * dim, hd, n_tokens, 3 * dim);  // out = P·V: B = Vᵀ (hd × N)
        for (int r0 = 0; r0 < n_tokens; r0 += kQueryBlock) {
          const int rows = std::min(kQueryBlock, n_tokens - r0);
          BackboneGemmABt(rows, q + static_cast<std::size_t>(r0) * 3 * dim, 3 * dim, k_packed, s.data(), n_tokens);
          detail::SoftmaxRows(s.data(), rows, n_tokens, n_tokens, scale);
          BackboneGemmABt(rows, s.data(), n_tokens, v_packed,
                          attn.data() + static_cast<std::size_t>(r0) * dim + static_cast<std::size_t>(h) * hd, dim);
        }
      }
    };
    if (workers == 1) {
      run(0);
    } else {
      dinemo::detail::ThreadPool::Instance().Run(workers, workers, run);
    }
  }

  /// The positional rows of the patches for an h0 × w0 grid, as interpolate_pos_encoding.
  const std::vector<float>& PatchPositions(int h0, int w0, bool square_input) {
    if (h0 == pos_h && w0 == pos_w && static_cast<int>(square_input) == pos_square) return pos_grid;
    const int m = cfg.pos_side, dim = cfg.embed_dim;
    const float* grid = pos.data() + dim;  // (M, M, D) after the class row
    if (h0 * w0 == m * m && square_input) {
      pos_grid.assign(grid, grid + static_cast<std::size_t>(m) * m * dim);
    } else if (cfg.registers > 0) {
      pos_grid = Resample(grid, m, dim, AntialiasTaps(m, h0), AntialiasTaps(m, w0));
    } else {
      pos_grid = Resample(grid, m, dim, BicubicTaps(m, h0, (h0 + 0.1) / m), BicubicTaps(m, w0, (w0 + 0.1) / m));
    }
    pos_h = h0;
    pos_w = w0;
    pos_square = square_input;
    return pos_grid;
  }
};

Dinov2Model::Dinov2Model(TensorDict state_dict, int heads, const std::string& source)
    : impl_(std::make_unique<Impl>()) {
  StateDict sd(state_dict, source);
  UnchunkBlocks(state_dict, sd.prefix(), source);
  VitConfig& c = impl_->cfg;
  const CheckpointTensor* cls = sd.Find("cls_token");
  DINEMO_CHECK(cls->shape.size() == 3 && cls->shape[0] == 1 && cls->shape[1] == 1 && cls->shape[2] > 0 &&
                   cls->shape[2] <= (1 << 16),
               source, ": tensor '", sd.prefix(), "cls_token' has shape ", ShapeText(cls->shape), ", expected (1, 1, D)");
  const std::int64_t D = cls->shape[2];
  c.embed_dim = static_cast<int>(D);
  c.heads = heads > 0 ? heads : c.embed_dim / 64;
  DINEMO_CHECK(c.heads > 0 && c.embed_dim % c.heads == 0, source, ": embed dim ", D, " is not divisible into ",
               c.heads, " heads", heads > 0 ? "" : " (the default, D / 64; give the number of heads)");
  for (const auto& [name, t] : state_dict) {
    const std::string b = sd.prefix() + "blocks.";
    if (name.compare(0, b.size(), b) != 0) continue;
    const std::string rest = name.substr(b.size());
    const auto dot = rest.find('.');
    const std::string index = rest.substr(0, dot);
    DINEMO_CHECK(IsIndex(index), source, ": tensor '", name,
                 "' is not part of the DINOv2 ViT architecture (blocks.<i>.<name>)");
    c.depth = std::max(c.depth, std::stoi(index) + 1);
  }
  DINEMO_CHECK(c.depth > 0, source, ": no tensor 'blocks.0.*' (not a DINOv2 state dict)");
  const CheckpointTensor* pos = sd.Find("pos_embed");
  DINEMO_CHECK(pos != nullptr, source, ": tensor '", sd.prefix(), "pos_embed' is missing");
  DINEMO_CHECK(pos->shape.size() == 3 && pos->shape[0] == 1 && pos->shape[2] == D && pos->shape[1] >= 2, source,
               ": tensor '", sd.prefix(), "pos_embed' has shape ", ShapeText(pos->shape), ", expected (1, 1 + M², ", D, ")");
  c.pos_side = static_cast<int>(std::lround(std::sqrt(static_cast<double>(pos->shape[1] - 1))));
  DINEMO_CHECK(static_cast<std::int64_t>(c.pos_side) * c.pos_side == pos->shape[1] - 1, source, ": tensor '",
               sd.prefix(), "pos_embed' holds ", pos->shape[1] - 1, " patch positions, not a square M×M");
  if (const CheckpointTensor* r = sd.Find("register_tokens")) {
    DINEMO_CHECK(r->shape.size() == 3 && r->shape[0] == 1 && r->shape[2] == D && r->shape[1] > 0 &&
                     r->shape[1] <= 1024,
                 source, ": tensor '", sd.prefix(), "register_tokens' has shape ", ShapeText(r->shape),
                 ", expected (1, R, ", D, ")");
    c.registers = static_cast<int>(r->shape[1]);
    impl_->reg = sd.Take("register_tokens", r->shape);
  }
  // The FFN: the mlp (fc1, fc2) of ViT-S/B/L, or ViT-g's SwiGLU (w12, w3), told by block 0's keys.
  c.swiglu = sd.Find("blocks.0.mlp.w12.weight") != nullptr && sd.Find("blocks.0.mlp.fc1.weight") == nullptr;
  const char* const ffn_in = c.swiglu ? "blocks.0.mlp.w12.weight" : "blocks.0.mlp.fc1.weight";
  const CheckpointTensor* fc1 = sd.Find(ffn_in);
  DINEMO_CHECK(fc1 != nullptr, source, ": tensor '", sd.prefix(), ffn_in, "' is missing");
  DINEMO_CHECK(fc1->shape.size() == 2 && fc1->shape[0] > 0 && fc1->shape[0] <= (1 << 18) &&
                   (!c.swiglu || fc1->shape[0] % 2 == 0),
               source, ": tensor '", sd.prefix(), ffn_in, "' has shape ", ShapeText(fc1->shape), ", expected (",
               c.swiglu ? "2·hidden" : "hidden", ", ", D, ")");
  const std::int64_t H = c.swiglu ? fc1->shape[0] / 2 : fc1->shape[0];
  c.mlp_hidden = static_cast<int>(H);
  const std::int64_t H_in = c.swiglu ? 2 * H : H;  // the first FFN layer's outputs
  const std::string ffn1 = c.swiglu ? "mlp.w12." : "mlp.fc1.", ffn2 = c.swiglu ? "mlp.w3." : "mlp.fc2.";

  // Tensor `name`, a rows × cols weight, packed for the GEMM; the dense copy is freed.
  const auto TakePacked = [&sd](const std::string& name, std::int64_t rows, std::int64_t cols) {
    const std::vector<float> w = sd.Take(name, {rows, cols});
    return PackedGemmB(w.data(), rows, cols, cols);
  };
  impl_->cls = sd.Take("cls_token", {1, 1, D});
  impl_->pos = sd.Take("pos_embed", pos->shape);
  {
    const std::vector<float> w = sd.Take("patch_embed.proj.weight", {D, 3, kPatch, kPatch});  // D × kPatchLen
    impl_->patch_w = PackedGemmB(w.data(), D, kPatchLen, kPatchLen);
  }
  impl_->patch_b = sd.Take("patch_embed.proj.bias", {D});
  for (int i = 0; i < c.depth; ++i) {
    const std::string p = "blocks." + std::to_string(i) + ".";
    Block& b = impl_->blocks.emplace_back();
    b.n1w = sd.Take(p + "norm1.weight", {D});
    b.n1b = sd.Take(p + "norm1.bias", {D});
    b.qkvw = TakePacked(p + "attn.qkv.weight", 3 * D, D);
    b.qkvb = sd.Take(p + "attn.qkv.bias", {3 * D});
    b.projw = TakePacked(p + "attn.proj.weight", D, D);
    b.projb = sd.Take(p + "attn.proj.bias", {D});
    b.ls1 = sd.Take(p + "ls1.gamma", {D});
    b.n2w = sd.Take(p + "norm2.weight", {D});
    b.n2b = sd.Take(p + "norm2.bias", {D});
    b.fc1w = TakePacked(p + ffn1 + "weight", H_in, D);
    b.fc1b = sd.Take(p + ffn1 + "bias", {H_in});
    b.fc2w = TakePacked(p + ffn2 + "weight", D, H);
    b.fc2b = sd.Take(p + ffn2 + "bias", {D});
    b.ls2 = sd.Take(p + "ls2.gamma", {D});
  }
  impl_->norm_w = sd.Take("norm.weight", {D});
  impl_->norm_b = sd.Take("norm.bias", {D});
  sd.CheckAllUsed();
  impl_->sha256 = sd.Sha256Hex();
}

Dinov2Model::~Dinov2Model() = default;
Dinov2Model::Dinov2Model(Dinov2Model&&) noexcept = default;
Dinov2Model& Dinov2Model::operator=(Dinov2Model&&) noexcept = default;

const VitConfig& Dinov2Model::config() const { return impl_->cfg; }
const std::string& Dinov2Model::WeightsSha256() const { return impl_->sha256; }

void Dinov2Model::Forward(std::span<const float> input, int height, int width, std::span<const int> blocks,
                          int threads, std::span<float> out, const Dinov2Progress& progress) {
  Impl& m = *impl_;
  const VitConfig& c = m.cfg;
  DINEMO_CHECK(height >= kPatch && width >= kPatch && height % kPatch == 0 && width % kPatch == 0 &&
                   height <= (1 << 15) && width <= (1 << 15),
               "Dinov2Model::Forward: input ", height, "×", width, " is not a positive multiple of 14 on each side");
  DINEMO_CHECK(input.size() == 3 * static_cast<std::size_t>(height) * width, "Dinov2Model::Forward: ", input.size(),
               " input values for (3, ", height, ", ", width, ")");
  DINEMO_CHECK(!blocks.empty(), "Dinov2Model::Forward: no block requested");
  for (const int b : blocks)
    DINEMO_CHECK(b >= 0 && b < c.depth, "Dinov2Model::Forward: block ", b, " is outside [0, ", c.depth, ")");
  const int h0 = height / kPatch, w0 = width / kPatch, hw = h0 * w0;
  const int D = c.embed_dim, R = c.registers, N = 1 + R + hw;
  // Bounds the per-call buffers (the MLP's N × hidden activations: 192 MiB for ViT-B at the bound).
  DINEMO_CHECK(N <= kMaxTokens, "Dinov2Model::Forward: input ", height, "×", width, " gives ", N,
               " tokens, more than ", kMaxTokens, " (crop or resize the image)");
  const std::size_t out_dim = static_cast<std::size_t>(D) * blocks.size();
  DINEMO_CHECK(out.size() == static_cast<std::size_t>(hw) * out_dim, "Dinov2Model::Forward: output of ", out.size(),
               " values, expected ", static_cast<std::size_t>(hw) * out_dim);
  threads = dinemo::detail::ThreadPool::Resolve(threads);
  // The GEMM's per-thread buffers of every thread this call may use, so that later calls
  // allocate nothing, whichever threads the pool hands their tasks to.
  ReserveBackboneGemmBuffers(threads);

  // Patch embedding: im2col rows in the weight's (c, ky, kx) order, then one GEMM.
  m.patches.resize(static_cast<std::size_t>(hw) * kPatchLen);
  detail::ForRows(h0, threads, [&](int r0, int r1) {
    for (int r = r0; r < r1; ++r)
      for (int col = 0; col < w0; ++col) {
        float* p = m.patches.data() + (static_cast<std::size_t>(r) * w0 + col) * kPatchLen;
        for (int ch = 0; ch < 3; ++ch)
          for (int ky = 0; ky < kPatch; ++ky) {
            const float* src = input.data() + (static_cast<std::size_t>(ch) * height + r * kPatch + ky) * width +
                               static_cast<std::size_t>(col) * kPatch;
            std::memcpy(p + (ch * kPatch + ky) * kPatch, src, kPatch * sizeof(float));
          }
      }
  });
  m.x.resize(static_cast<std::size_t>(N) * D);
  float* patch_rows = m.x.data() + static_cast<std::size_t>(1 + R) * D;
  BackboneGemmABt(hw, m.patches.data(), kPatchLen, m.patch_w, patch_rows, D, threads);
  const std::vector<float>& pos = m.PatchPositions(h0, w0, height == width);
  for (std::size_t i = 0; i < static_cast<std::size_t>(hw); ++i)
    for (int k = 0; k < D; ++k) patch_rows[i * D + k] += m.patch_b[k] + pos[i * D + k];
  for (int k = 0; k < D; ++k) m.x[k] = m.cls[k] + m.pos[k];
  std::copy(m.reg.begin(), m.reg.end(), m.x.begin() + D);

  // Blocks; the patch rows of the requested blocks are kept for the final norm.
  std::vector<int>& slot = m.slot;
  slot.assign(static_cast<std::size_t>(c.depth), -1);
  int slots = 0;
  for (const int b : blocks)
    if (slot[static_cast<std::size_t>(b)] < 0) slot[static_cast<std::size_t>(b)] = slots++;
  m.captured.resize(static_cast<std::size_t>(slots) * hw * D);
  m.y.resize(static_cast<std::size_t>(N) * D);
  m.qkv.resize(static_cast<std::size_t>(N) * 3 * D);
  m.attn.resize(static_cast<std::size_t>(N) * D);
  m.tmp.resize(static_cast<std::size_t>(N) * D);
  m.hid.resize(static_cast<std::size_t>(N) * c.mlp_hidden);
  if (c.swiglu) m.hid2.resize(static_cast<std::size_t>(N) * 2 * c.mlp_hidden);
  const int last = *std::max_element(blocks.begin(), blocks.end());
  if (progress) progress(0, last + 1);
  for (int bi = 0; bi <= last; ++bi) {
    const Block& b = m.blocks[static_cast<std::size_t>(bi)];
    detail::ForRows(N, threads, [&](int r0, int r1) {
      LayerNormRows(m.x.data(), r0, r1, D, b.n1w.data(), b.n1b.data(), m.y.data(), D);
    });
    m.Linear(m.y.data(), N, D, b.qkvw, b.qkvb, 3 * D, m.qkv.data(), threads, Epilogue::kBias);
    m.Attention(N, threads);
    m.Linear(m.attn.data(), N, D, b.projw, b.projb, D, m.tmp.data(), threads, Epilogue::kResidual, &b.ls1);
    detail::ForRows(N, threads, [&](int r0, int r1) {
      LayerNormRows(m.x.data(), r0, r1, D, b.n2w.data(), b.n2b.data(), m.y.data(), D);
    });
    if (c.swiglu) {  // hid = silu(x1) ⊙ x2, (x1, x2) the halves of w12(y)
      const int H = c.mlp_hidden;
      m.Linear(m.y.data(), N, D, b.fc1w, b.fc1b, 2 * H, m.hid2.data(), threads, Epilogue::kBias);
      detail::ForRows(N, threads, [&](int r0, int r1) {
        for (int i = r0; i < r1; ++i) {
          const float* in = m.hid2.data() + static_cast<std::size_t>(i) * 2 * H;
          const Eigen::Map<const Eigen::ArrayXf> x1(in, H), x2(in + H, H);
          Eigen::Map<Eigen::ArrayXf>(m.hid.data() + static_cast<std::size_t>(i) * H, H) = x1 / (1.0f + (-x1).exp()) * x2;
        }
      });
    } else {
      m.Linear(m.y.data(), N, D, b.fc1w, b.fc1b, c.mlp_hidden, m.hid.data(), threads, Epilogue::kGelu);
    }
    m.Linear(m.hid.data(), N, c.mlp_hidden, b.fc2w, b.fc2b, D, m.tmp.data(), threads, Epilogue::kResidual, &b.ls2);
    if (const int s = slot[static_cast<std::size_t>(bi)]; s >= 0)
      std::copy(patch_rows, patch_rows + static_cast<std::size_t>(hw) * D,
                m.captured.begin() + static_cast<std::ptrdiff_t>(static_cast<std::size_t>(s) * hw * D));
    if (progress) progress(bi + 1, last + 1);
  }
  for (std::size_t k = 0; k < blocks.size(); ++k) {
    const float* src = m.captured.data() + static_cast<std::size_t>(slot[static_cast<std::size_t>(blocks[k])]) * hw * D;
    detail::ForRows(hw, threads, [&](int r0, int r1) {
      LayerNormRows(src, r0, r1, D, m.norm_w.data(), m.norm_b.data(), out.data() + k * D, out_dim);
    });
  }
}

// ------------------------------------------------------------------------------------------------

void Dinov2Options::Check() const {
  DINEMO_CHECK(heads >= 0 && heads <= 4096, "Dinov2Options.heads must be in [0, 4096], got ", heads);
  DINEMO_CHECK(threads >= 0 && threads <= 1024, "Dinov2Options.threads must be in [0, 1024], got ", threads);
  for (int c = 0; c < 3; ++c) {
    DINEMO_CHECK(std::isfinite(mean[c]), "Dinov2Options.mean[", c, "] is not finite");
    DINEMO_CHECK(std::isfinite(std[c]) && std[c] > 0.0f, "Dinov2Options.std[", c, "] must be positive, got ", std[c]);
  }
  if (pca) pca->Check("Dinov2Options.pca");
}

namespace {
TensorDict ReadOptionsCheckpoint(const Dinov2Options& o) {
  o.Check();
  DINEMO_CHECK(!o.checkpoint_path.empty(), "Dinov2Options.checkpoint_path is empty");
  return ReadCheckpoint(o.checkpoint_path);
}
}  // namespace

Dinov2Extractor::Dinov2Extractor(Dinov2Options options)
    : Dinov2Extractor(ReadOptionsCheckpoint(options), options.checkpoint_path, options) {}

Dinov2Extractor::Dinov2Extractor(TensorDict state_dict, const std::string& source, Dinov2Options options)
    : options_(std::move(options)), model_(std::move(state_dict), options_.heads, source) {
  Init(source);
}

void Dinov2Extractor::Init(const std::string& source) {
  options_.Check();
  const int depth = model_.config().depth;
  if (options_.blocks.empty()) blocks_ = {depth - 1};
  for (const int b : options_.blocks) {
    DINEMO_CHECK(b >= -depth && b < depth, source, ": Dinov2Options.blocks holds ", b, ", outside [", -depth, ", ",
                 depth, ") for a model of ", depth, " blocks");
    blocks_.push_back(b < 0 ? depth + b : b);
  }
  source_ = source;
  const VitConfig& c = model_.config();
  std::ostringstream id;
  id << "dinov2:" << std::filesystem::path(source).stem().string() << "@" << model_.WeightsSha256().substr(0, 16)
     << ":input=multiple:stride=" << kPatch << ":dim=" << c.embed_dim * static_cast<int>(blocks_.size())
     << ":embed=" << c.embed_dim << ":depth=" << c.depth << ":heads=" << c.heads << ":registers=" << c.registers
     << ":blocks=";
  for (std::size_t i = 0; i < blocks_.size(); ++i) id << (i ? "," : "") << blocks_[i];
  id << ":norm=" << (options_.normalize ? 1 : 0);
  unprojected_identity_ = id.str();
  SetPca(options_.pca);
}

void Dinov2Extractor::SetPca(std::shared_ptr<const FeaturePca> pca) {
  const int unprojected = model_.config().embed_dim * static_cast<int>(blocks_.size());
  if (pca)
    DINEMO_CHECK(pca->InputDim() == unprojected, source_, ": Dinov2Options.pca takes features of dimension ",
                 pca->InputDim(), ", the blocks give ", unprojected);
  options_.pca = std::move(pca);
  dim_ = options_.pca ? options_.pca->OutputDim() : unprojected;
  identity_ = unprojected_identity_;
  if (options_.pca) identity_ += ":pca=" + std::to_string(dim_) + "@" + options_.pca->Sha256().substr(0, 16);
}

std::vector<float> Dinov2Extractor::NetworkInput(const ImageViewU8& image, int* height, int* width) const {
  std::vector<float> in;
  FillInput(image, in, height, width);
  return in;
}

void Dinov2Extractor::FillInput(const ImageViewU8& image, std::vector<float>& in, int* height, int* width) const {
  DINEMO_CHECK(image.height >= kPatch && image.width >= kPatch, "Dinov2Extractor: image ", image.height, "×",
               image.width, " is smaller than one 14×14 patch");
  DINEMO_CHECK(image.data.size() == static_cast<std::size_t>(image.height) * image.width * 3, "Dinov2Extractor: ",
               image.data.size(), " bytes for a ", image.height, "×", image.width, "×3 image");
  const int h = image.height / kPatch * kPatch, w = image.width / kPatch * kPatch;
  in.resize(3 * static_cast<std::size_t>(h) * w);
  for (int r = 0; r < h; ++r)
    for (int col = 0; col < w; ++col) {
      const std::uint8_t* p = image.At(r, col);
      for (int ch = 0; ch < 3; ++ch)
        in[(static_cast<std::size_t>(ch) * h + r) * w + col] =
            (static_cast<float>(p[ch]) / 255.0f - options_.mean[ch]) / options_.std[ch];
    }
  *height = h;
  *width = w;
}

FeatureMap<float> Dinov2Extractor::Extract(const ImageViewU8& image) {
  int h = 0, w = 0;
  FillInput(image, input_, &h, &w);
  const int dim = model_.config().embed_dim * static_cast<int>(blocks_.size());
  FeatureMap<float> fm(h / kPatch, w / kPatch, dim, kPatch);
  model_.Forward(input_, h, w, blocks_, options_.threads, {fm.data(), fm.NumPixels() * static_cast<std::size_t>(dim)},
                 options_.on_block);
  if (options_.normalize) {
    // Each block's part to unit length, then the pixel: every block weighs the same.
    const int D = model_.config().embed_dim;
    if (blocks_.size() > 1) {
      auto m = fm.Matrix();
      for (Eigen::Index i = 0; i < m.rows(); ++i)
        for (std::size_t k = 0; k < blocks_.size(); ++k) {
          auto part = m.row(i).segment(static_cast<Eigen::Index>(k) * D, D);
          const float n = part.norm();
          if (n > 0.0f) part /= n;
        }
    }
    fm.Normalize();
  }
  if (options_.pca) return options_.pca->Project(fm, options_.normalize);
  return fm;
}

}  // namespace dinemo::backbone
