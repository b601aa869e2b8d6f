// Native forward of a Keras functional CNN (include/dinemo/backbone/cnn_graph.hpp).
#include "dinemo/backbone/cnn_graph.hpp"

#include <algorithm>
#include <cmath>
#include <map>
#include <set>

#include "dinemo/backbone/cnn_kernels.hpp"
#include "dinemo/backbone/gemm.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/core/thread_pool.hpp"

namespace dinemo::backbone {
namespace {

constexpr float kInf = std::numeric_limits<float>::infinity();

bool IsIdentityClamp(float lo, float hi) { return lo == -kInf && hi == kInf; }

/// (lo, hi) of a Keras activation name.
void ActivationClamp(const std::string& source, const TfjsLayer& l, float* lo, float* hi) {
  if (l.activation == "linear") {
    *lo = -kInf, *hi = kInf;
  } else if (l.activation == "relu") {
    *lo = 0.0f, *hi = kInf;
  } else if (l.activation == "relu6") {
    *lo = 0.0f, *hi = 6.0f;
  } else {
    Fail(source, ": layer '", l.name, "' has activation '", l.activation,
         "', which the native forward does not run (linear, relu, relu6)");
  }
}

void CheckShape(const std::string& source, const std::string& layer, const std::string& what, const TfjsTensor& t,
                const std::vector<int>& expected) {
  if (t.shape == expected) return;
  std::string got, want;
  for (int d : t.shape) got += (got.empty() ? "" : ", ") + std::to_string(d);
  for (int d : expected) want += (want.empty() ? "" : ", ") + std::to_string(d);
  Fail(source, ": weight '", layer, "/", what, "' has shape [", got, "], layer '", layer, "' needs [", want, "]");
}

}  // namespace

CnnGraph::CnnGraph(const TfjsModel& model, std::vector<std::string> outputs) : source_(model.path) {
  DINEMO_CHECK(!outputs.empty(), source_, ": no output layer requested");
  std::map<std::string, std::size_t> index;
  for (std::size_t i = 0; i < model.layers.size(); ++i) {
    DINEMO_CHECK(index.emplace(model.layers[i].name, i).second, source_, ": two layers are named '",
                 model.layers[i].name, "'");
  }
  // The layers the outputs depend on, and how often each is read (a requested one once more, so
  // that it is never folded away).
  std::vector<char> needed(model.layers.size(), 0);
  std::vector<int> readers(model.layers.size(), 0);
  std::vector<std::size_t> stack;
  for (const auto& name : outputs) {
    const auto it = index.find(name);
    DINEMO_CHECK(it != index.end(), source_, ": requested layer '", name, "' is not in the model");
    readers[it->second] += 1;
    stack.push_back(it->second);
  }
  while (!stack.empty()) {
    const std::size_t i = stack.back();
    stack.pop_back();
    if (needed[i]) continue;
    needed[i] = 1;
    for (const auto& in : model.layers[i].inputs) {
      const auto it = index.find(in);
      DINEMO_CHECK(it != index.end(), source_, ": layer '", model.layers[i].name, "' reads '", in,
                   "', which the topology does not define");
      stack.push_back(it->second);
    }
  }
  for (std::size_t i = 0; i < model.layers.size(); ++i) {
    if (!needed[i]) continue;
    for (const auto& in : model.layers[i].inputs) readers[index.at(in)] += 1;
  }

  std::vector<int> op_of(model.layers.size(), -1);  // layer → op holding its output
  std::vector<char> dead;
  bool have_input = false;
  for (std::size_t li = 0; li < model.layers.size(); ++li) {
    if (!needed[li]) continue;
    const TfjsLayer& l = model.layers[li];
    std::vector<int> in_ops;
    for (const auto& in : l.inputs) {
      const int o = op_of[index.at(in)];
      DINEMO_CHECK(o >= 0, source_, ": layer '", l.name, "' reads '", in,
                   "', which comes later in the file (the layers are not in topological order)");
      in_ops.push_back(o);
    }
    const auto need_inputs = [&](std::size_t n) {
      DINEMO_CHECK(n == 0 ? in_ops.empty() : in_ops.size() == n, source_, ": layer '", l.name, "' (", l.class_name,
                   ") has ", in_ops.size(), " inputs, expected ", n);
    };
    // A single-reader, unrequested producer of the given kinds with no activation yet: the layer
    // can be folded into it.
    const auto foldable_into = [&](std::initializer_list<OpKind> kinds) -> int {
      if (in_ops.size() != 1) return -1;
      const std::size_t producer_layer = index.at(l.inputs[0]);
      Op& p = ops_[static_cast<std::size_t>(in_ops[0])];
      if (readers[producer_layer] != 1 || !IsIdentityClamp(p.lo, p.hi)) return -1;
      for (const OpKind k : kinds) {
        if (p.kind == k) return in_ops[0];
      }
      return -1;
    };
    Op op;
    op.name = l.name;
    op.inputs = in_ops;
    if (!in_ops.empty()) {
      op.channels = ops_[static_cast<std::size_t>(in_ops[0])].channels;
      op.stride = ops_[static_cast<std::size_t>(in_ops[0])].stride;
    }
    const std::string& c = l.class_name;
    if (c == "InputLayer") {
      need_inputs(0);
      DINEMO_CHECK(!have_input, source_, ": more than one InputLayer is needed ('", l.name, "')");
      have_input = true;
      op.kind = OpKind::kInput;
      op.channels = l.input_shape[2] > 0 ? l.input_shape[2] : 3;
      input_channels_ = op.channels;
    } else if (c == "ZeroPadding2D") {
      need_inputs(1);
      op.kind = OpKind::kPad;
      op.pad = l.padding;
    } else if (c == "Conv2D" || c == "DepthwiseConv2D") {
      need_inputs(1);
      const bool depthwise = c == "DepthwiseConv2D";
      op.kind = depthwise ? OpKind::kDepthwise : OpKind::kConv;
      op.kh = l.kernel[0], op.kw = l.kernel[1], op.sh = l.strides[0], op.sw = l.strides[1];
      op.dh = l.dilation[0], op.dw = l.dilation[1];
      op.same = l.same_padding;
      DINEMO_CHECK(!(op.dh > 1 && op.sh > 1) && !(op.dw > 1 && op.sw > 1), source_, ": layer '", l.name,
                   "' has both strides and dilation above 1, which Keras does not allow");
      ActivationClamp(source_, l, &op.lo, &op.hi);
      const int cin = op.channels;
      const int taps = op.kh * op.kw;
      if (depthwise) {
        DINEMO_CHECK(l.depth_multiplier == 1, source_, ": layer '", l.name, "' has depth_multiplier ",
                     l.depth_multiplier, ", only 1 is supported");
        const TfjsTensor& k = model.Weight(l.name, "depthwise_kernel");
        CheckShape(source_, l.name, "depthwise_kernel", k, {op.kh, op.kw, cin, 1});
        op.weights = k.values;  // (i, j, channel): already the kernel's layout
      } else {
        const TfjsTensor& k = model.Weight(l.name, "kernel");
        CheckShape(source_, l.name, "kernel", k, {op.kh, op.kw, cin, l.filters});
        op.channels = l.filters;
        const std::size_t K = static_cast<std::size_t>(taps) * cin;
        op.weights.resize(K * l.filters);
        for (std::size_t r = 0; r < K; ++r) {
          for (int o = 0; o < l.filters; ++o) op.weights[o * K + r] = k.values[r * l.filters + o];
        }
      }
      if (l.use_bias) {
        const TfjsTensor& b = model.Weight(l.name, "bias");
        CheckShape(source_, l.name, "bias", b, {op.channels});
        op.bias = b.values;
      }
      op.stride *= std::max(op.sh, op.sw);
      // A ZeroPadding2D read by this convolution only becomes its padding.
      const int p = in_ops[0];
      if (ops_[static_cast<std::size_t>(p)].kind == OpKind::kPad && readers[index.at(l.inputs[0])] == 1) {
        op.pad = ops_[static_cast<std::size_t>(p)].pad;
        op.inputs = ops_[static_cast<std::size_t>(p)].inputs;
        dead[static_cast<std::size_t>(p)] = 1;
      }
    } else if (c == "BatchNormalization") {
      need_inputs(1);
      const int C = op.channels;
      const TfjsTensor& mean = model.Weight(l.name, "moving_mean");
      const TfjsTensor& var = model.Weight(l.name, "moving_variance");
      CheckShape(source_, l.name, "moving_mean", mean, {C});
      CheckShape(source_, l.name, "moving_variance", var, {C});
      std::vector<float> s(static_cast<std::size_t>(C)), b(static_cast<std::size_t>(C));
      const TfjsTensor* gamma = l.scale ? &model.Weight(l.name, "gamma") : nullptr;
      const TfjsTensor* beta = l.center ? &model.Weight(l.name, "beta") : nullptr;
      if (gamma) CheckShape(source_, l.name, "gamma", *gamma, {C});
      if (beta) CheckShape(source_, l.name, "beta", *beta, {C});
      for (int k = 0; k < C; ++k) {
        const double v = static_cast<double>(var.values[k]) + l.epsilon;
        DINEMO_CHECK(v > 0, source_, ": layer '", l.name, "': moving_variance + epsilon of channel ", k,
                     " is not positive");
        const double sk = (gamma ? gamma->values[k] : 1.0) / std::sqrt(v);
        s[k] = static_cast<float>(sk);
        b[k] = static_cast<float>((beta ? beta->values[k] : 0.0) - mean.values[k] * sk);
      }
      const int into = foldable_into({OpKind::kConv, OpKind::kDepthwise});
      if (into >= 0) {
        Op& p = ops_[static_cast<std::size_t>(into)];
        const std::size_t per = p.weights.size() / static_cast<std::size_t>(C);
        if (p.kind == OpKind::kConv) {
          for (int o = 0; o < C; ++o) {
            for (std::size_t r = 0; r < per; ++r) p.weights[o * per + r] *= s[o];
          }
        } else {
          for (std::size_t t = 0; t < per; ++t) {
            for (int k = 0; k < C; ++k) p.weights[t * C + k] *= s[k];
          }
        }
        if (p.bias.empty()) p.bias.assign(static_cast<std::size_t>(C), 0.0f);
        for (int k = 0; k < C; ++k) p.bias[k] = p.bias[k] * s[k] + b[k];
        p.name = l.name;
        op_of[li] = into;
        continue;
      }
      op.kind = OpKind::kAffine;
      op.scale = std::move(s);
      op.bias = std::move(b);
    } else if (c == "ReLU" || c == "Activation") {
      need_inputs(1);
      if (c == "ReLU") {
        DINEMO_CHECK(l.negative_slope == 0.0 && l.threshold == 0.0, source_, ": layer '", l.name,
                     "' has negative_slope or threshold, which the native forward does not run");
        DINEMO_CHECK(!(l.max_value < 0), source_, ": layer '", l.name, "' has a negative max_value");
        op.lo = 0.0f;
        op.hi = static_cast<float>(l.max_value);
      } else {
        ActivationClamp(source_, l, &op.lo, &op.hi);
      }
      const int into = foldable_into({OpKind::kConv, OpKind::kDepthwise, OpKind::kAdd, OpKind::kAffine});
      if (into >= 0) {
        Op& p = ops_[static_cast<std::size_t>(into)];
        p.lo = op.lo, p.hi = op.hi;
        p.name = l.name;
        op_of[li] = into;
        continue;
      }
      op.kind = OpKind::kClamp;
    } else if (c == "Add") {
      DINEMO_CHECK(in_ops.size() >= 2, source_, ": layer '", l.name, "' (Add) has ", in_ops.size(), " inputs");
      op.kind = OpKind::kAdd;
      for (const int o : in_ops) {
        DINEMO_CHECK(ops_[static_cast<std::size_t>(o)].channels == op.channels, source_, ": layer '", l.name,
                     "' (Add) adds tensors of ", op.channels, " and ", ops_[static_cast<std::size_t>(o)].channels,
                     " channels");
        op.stride = std::max(op.stride, ops_[static_cast<std::size_t>(o)].stride);
      }
    } else {
      Fail(source_, ": layer '", l.name, "' has class '", c,
           "', which the native forward does not run (InputLayer, ZeroPadding2D, Conv2D, DepthwiseConv2D, "
           "BatchNormalization, ReLU, Activation, Add)");
    }
    op_of[li] = static_cast<int>(ops_.size());
    ops_.push_back(std::move(op));
    dead.push_back(0);
  }
  DINEMO_CHECK(have_input, source_, ": the requested layers depend on no InputLayer");

  // Drop the folded ops and renumber.
  std::vector<int> remap(ops_.size(), -1);
  std::vector<Op> kept;
  for (std::size_t i = 0; i < ops_.size(); ++i) {
    if (dead[i]) continue;
    remap[i] = static_cast<int>(kept.size());
    kept.push_back(std::move(ops_[i]));
  }
  for (auto& op : kept) {
    for (auto& in : op.inputs) in = remap[static_cast<std::size_t>(in)];
  }
  ops_ = std::move(kept);
  for (const auto& name : outputs) {
    outputs_.push_back(remap[static_cast<std::size_t>(op_of[index.at(name)])]);
  }
  output_names_ = std::move(outputs);
  AssignSlots();
}

void CnnGraph::AssignSlots() {
  const int n = static_cast<int>(ops_.size());
  std::vector<int> last_use(static_cast<std::size_t>(n), -1);
  for (int i = 0; i < n; ++i) {
    for (const int in : ops_[static_cast<std::size_t>(i)].inputs) last_use[static_cast<std::size_t>(in)] = i;
  }
  for (const int o : outputs_) last_use[static_cast<std::size_t>(o)] = n;  // kept to the end
  std::vector<int> free_slots;
  int num_slots = 0;
  for (int i = 0; i < n; ++i) {
    Op& op = ops_[static_cast<std::size_t>(i)];
    if (op.kind != OpKind::kInput) {
      if (free_slots.empty()) {
        op.slot = num_slots++;
      } else {
        op.slot = free_slots.back();
        free_slots.pop_back();
      }
    }
    for (int j = 0; j <= i; ++j) {
      const Op& p = ops_[static_cast<std::size_t>(j)];
      if (last_use[static_cast<std::size_t>(j)] == i && p.slot >= 0) free_slots.push_back(p.slot);
    }
  }
  slots_.resize(static_cast<std::size_t>(num_slots));
}

void CnnGraph::Forward(const float* input, int height, int width, int threads, const ForwardProgress& progress) {
  DINEMO_CHECK(input != nullptr && height > 0 && width > 0, source_, ": Forward needs a non-empty input, got ", height,
               "x", width);
  threads = dinemo::detail::ThreadPool::Resolve(threads);
  // The GEMM's per-thread buffers of every thread this call may use (as Dinov2Model::Forward).
  ReserveBackboneGemmBuffers(threads);
  input_ = input;
  const int steps = static_cast<int>(ops_.size());
  if (progress) progress(0, steps);
  int done = 0;
  for (Op& op : ops_) {
    // Once per op, after its work.
    const auto report = [&] {
      if (progress) progress(++done, steps);
    };
    const auto data_of = [&](int i) -> const float* {
      const Op& p = ops_[static_cast<std::size_t>(i)];
      return p.kind == OpKind::kInput ? input_ : slots_[static_cast<std::size_t>(p.slot)].data();
    };
    const Op* in = op.inputs.empty() ? nullptr : &ops_[static_cast<std::size_t>(op.inputs[0])];
    ConvGeometry g;
    switch (op.kind) {
      case OpKind::kInput:
        op.h = height, op.w = width;
        break;
      case OpKind::kPad:
        op.h = in->h + op.pad[0] + op.pad[1];
        op.w = in->w + op.pad[2] + op.pad[3];
        break;
      case OpKind::kConv:
      case OpKind::kDepthwise: {
        const AxisGeometry ah = ConvAxis(in->h, op.kh, op.sh, op.dh, op.same, op.pad[0], op.pad[1]);
        const AxisGeometry aw = ConvAxis(in->w, op.kw, op.sw, op.dw, op.same, op.pad[2], op.pad[3]);
        DINEMO_CHECK(ah.out > 0 && aw.out > 0, source_, ": input ", height, "x", width, " is too small for layer '",
                     op.name, "' (its input is ", in->h, "x", in->w, ")");
        op.h = ah.out, op.w = aw.out;
        g = {in->h, in->w, in->channels, op.h, op.w, op.channels, op.kh, op.kw, op.sh, op.sw, op.dh, op.dw,
             ah.pad_before, aw.pad_before};
        break;
      }
      default:
        op.h = in->h, op.w = in->w;
        for (const int i : op.inputs) {
          const Op& p = ops_[static_cast<std::size_t>(i)];
          DINEMO_CHECK(p.h == op.h && p.w == op.w, source_, ": layer '", op.name, "' combines ", op.h, "x", op.w,
                       " and ", p.h, "x", p.w, " tensors (input ", height, "x", width, ")");
        }
    }
    if (op.kind == OpKind::kInput) {
      report();
      continue;
    }
    const std::size_t count = static_cast<std::size_t>(op.h) * op.w * op.channels;
    auto& buf = slots_[static_cast<std::size_t>(op.slot)];
    if (buf.size() < count) buf.resize(count);
    float* y = buf.data();
    const float* x = data_of(op.inputs[0]);
    const int C = op.channels;
    switch (op.kind) {
      case OpKind::kPad: {
        std::fill_n(y, count, 0.0f);
        const std::size_t row = static_cast<std::size_t>(in->w) * C;
        for (int r = 0; r < in->h; ++r) {
          std::copy_n(x + r * row, row, y + ((static_cast<std::size_t>(r) + op.pad[0]) * op.w + op.pad[2]) * C);
        }
        break;
      }
      case OpKind::kConv:
        Conv2D(x, g, op.weights.data(), op.bias.empty() ? nullptr : op.bias.data(), op.lo, op.hi, y, scratch_,
               threads);
        break;
      case OpKind::kDepthwise:
        DepthwiseConv2D(x, g, op.weights.data(), op.bias.empty() ? nullptr : op.bias.data(), op.lo, op.hi, y,
                        threads);
        break;
      case OpKind::kAffine:
        for (std::size_t p = 0; p < count; p += static_cast<std::size_t>(C)) {
          for (int k = 0; k < C; ++k) y[p + k] = std::min(std::max(x[p + k] * op.scale[k] + op.bias[k], op.lo), op.hi);
        }
        break;
      case OpKind::kClamp:
        for (std::size_t p = 0; p < count; ++p) y[p] = std::min(std::max(x[p], op.lo), op.hi);
        break;
      case OpKind::kAdd: {
        std::copy_n(x, count, y);
        for (std::size_t i = 1; i < op.inputs.size(); ++i) {
          const float* z = data_of(op.inputs[i]);
          for (std::size_t p = 0; p < count; ++p) y[p] += z[p];
        }
        if (!IsIdentityClamp(op.lo, op.hi)) {
          for (std::size_t p = 0; p < count; ++p) y[p] = std::min(std::max(y[p], op.lo), op.hi);
        }
        break;
      }
      default:
        break;
    }
    report();
  }
}

ActivationView CnnGraph::Output(std::size_t i) const {
  DINEMO_CHECK(i < outputs_.size(), source_, ": output ", i, " of ", outputs_.size());
  const Op& op = ops_[static_cast<std::size_t>(outputs_[i])];
  const float* data = op.kind == OpKind::kInput ? input_ : slots_[static_cast<std::size_t>(op.slot)].data();
  return {data, op.h, op.w, op.channels};
}

int CnnGraph::OutputStride(std::size_t i) const {
  DINEMO_CHECK(i < outputs_.size(), source_, ": output ", i, " of ", outputs_.size());
  return ops_[static_cast<std::size_t>(outputs_[i])].stride;
}

int CnnGraph::OutputChannels(std::size_t i) const {
  DINEMO_CHECK(i < outputs_.size(), source_, ": output ", i, " of ", outputs_.size());
  return ops_[static_cast<std::size_t>(outputs_[i])].channels;
}

}  // namespace dinemo::backbone
