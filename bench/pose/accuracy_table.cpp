// Accuracy tables on the simulated benchmark (synth/feature_dataset.hpp), generated in
// memory: Ceres refinement vs NeMo's 300-step Adam from the same initialisations, NeMo vs DINeMo
// likelihood, with and without masks, occlusion levels L0–L3, and accuracy against the front/back
// and left/right ambiguity knobs. Prints markdown tables (Acc@π/6, Acc@π/18, MedErr, ms/image).
//
// Usage: accuracy_table [images=40] [seed=1] [threads=2] [adam=1] [knobs=1] [levels=0123]
//                       [noise=0.5] [refine=1] [pyr=3] [iters=10] [init_level=-1] [init_stride=1] [minimizer=bfgs|lm]
//                       [clamp=1]
//                       [polish=12] [probe=3] [descent=0]
//                       [cost=dense] [init=dense] [only=ceres]
// ms/image is the median CPU time of the thread running PoseEstimator::Estimate (single-threaded;
// images run on `threads` threads, one estimator each).
#include <algorithm>
#include <ctime>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <numbers>
#include <string>
#include <thread>
#include <vector>

#include "dinemo/ceres.hpp"
#include "dinemo/core/rotation_metrics.hpp"
#include "dinemo/synth/feature_dataset.hpp"

using namespace dinemo;

namespace {
std::map<std::string, std::string> g_args;
double Arg(const std::string& k, double def) {
  auto it = g_args.find(k);
  return it == g_args.end() ? def : std::atof(it->second.c_str());
}
std::string ArgS(const std::string& k, const std::string& def) {
  auto it = g_args.find(k);
  return it == g_args.end() ? def : it->second;
}

// CPU time of the calling thread: the shared VM's load makes wall times meaningless.
double ThreadCpuMs() {
  timespec ts{};
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return 1e3 * static_cast<double>(ts.tv_sec) + 1e-6 * static_cast<double>(ts.tv_nsec);
}

struct Variant {
  std::string name;
  Optimizer optimizer;
  LikelihoodVariant likelihood;
  bool mask;
};

struct Result {
  PoseAccuracy acc;
  double ms = 0;
};

PoseEstimator<>::Options MakeOptions(const Variant& v) {
  PoseEstimator<>::Options o;
  o.optimizer = v.optimizer;
  o.likelihood.variant = v.likelihood;
  o.compute_covariance = false;
  o.num_refine = static_cast<int>(Arg("refine", o.num_refine));
  o.pyramid_levels = static_cast<int>(Arg("pyr", o.pyramid_levels));
  o.level_iterations = static_cast<int>(Arg("iters", o.level_iterations));
  o.init_level = static_cast<int>(Arg("init_level", o.init_level));
  o.init_vertex_stride = static_cast<int>(Arg("init_stride", o.init_vertex_stride));
  o.clamp_unmasked_gain = Arg("clamp", o.clamp_unmasked_gain ? 1 : 0) != 0;
  if (const std::string m = ArgS("minimizer", "bfgs"); m == "lm") {
    o.vertex_score_minimizer = VertexScoreMinimizer::kLevenbergMarquardt;
  } else if (m != "bfgs") {
    std::fprintf(stderr, "accuracy_table: minimizer must be bfgs or lm, got '%s'\n", m.c_str());
    std::exit(2);
  }
  o.dense_polish_iterations = static_cast<int>(Arg("polish", o.dense_polish_iterations));
  o.viewpoint_probe_degrees = Arg("probe", o.viewpoint_probe_degrees);
  o.coarse_descent_steps = static_cast<int>(Arg("descent", o.coarse_descent_steps));
  o.silhouette_polish = Arg("silhouette", o.silhouette_polish ? 1 : 0) != 0;
  if (ArgS("cost", "") == "dense") o.cost = RefinementCost::kDense;
  if (ArgS("init", "") == "dense") o.init_scoring = InitScoring::kDense;
  // Adam refines the same hypotheses as Ceres (same ranking), from NeMo's grid.
  return o;
}

Result Run(const synth::SynthFeatureGenerator& gen, const Variant& v, synth::OcclusionLevel level, int images,
           int threads, std::vector<double>* errors_out = nullptr) {
  std::vector<double> errors(static_cast<std::size_t>(images));
  std::vector<double> ms(static_cast<std::size_t>(images));
  const PinholeCamerad cam = gen.options().FeatureCamera();
  auto work = [&](int tid) {
    PoseEstimator<> est(MakeOptions(v));
    for (int i = tid; i < images; i += threads) {
      const synth::FeatureSample s = gen.Generate(i, level);
      const double t0 = ThreadCpuMs();
      const PoseEstimate e = est.Estimate(gen.neural_mesh(), s.features, cam, v.mask ? &s.mask : nullptr);
      ms[static_cast<std::size_t>(i)] = ThreadCpuMs() - t0;
      errors[static_cast<std::size_t>(i)] =
          GeodesicError(ViewpointRotation(s.record.viewpoint), ViewpointRotation(e.viewpoint));
    }
  };
  std::vector<std::thread> pool;
  for (int t = 0; t < threads; ++t) pool.emplace_back(work, t);
  for (auto& t : pool) t.join();
  Result r;
  r.acc = SummarizeRotationErrors(errors);
  std::sort(ms.begin(), ms.end());
  r.ms = ms[ms.size() / 2];
  if (errors_out) *errors_out = errors;
  return r;
}

void Row(const std::string& label, const Result& r) {
  std::printf("| %s | %.1f | %.1f | %.2f | %.1f |\n", label.c_str(), 100 * r.acc.acc_pi_6, 100 * r.acc.acc_pi_18,
              r.acc.median_deg, r.ms);
  std::fflush(stdout);
}
}  // namespace

int main(int argc, char** argv) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const auto eq = a.find('=');
    if (eq == std::string::npos) {
      std::fprintf(stderr, "accuracy_table: arguments are key=value, got '%s'\n", a.c_str());
      return 2;
    }
    g_args[a.substr(0, eq)] = a.substr(eq + 1);
  }
  const int images = static_cast<int>(Arg("images", 40));
  const int threads = std::max(1, static_cast<int>(Arg("threads", 2)));
  const bool adam = Arg("adam", 1) != 0;
  const std::string levels = ArgS("levels", "0123");
  const std::string only = ArgS("only", "");

  synth::SynthFeatureOptions so;
  so.seed = static_cast<std::uint64_t>(Arg("seed", 1));
  so.noise = Arg("noise", so.noise);
  const synth::SynthFeatureGenerator gen(so);

  std::vector<Variant> variants = {
      {"Ceres, DINeMo likelihood, mask", Optimizer::kCeres, LikelihoodVariant::kDinemo, true},
      {"Ceres, DINeMo likelihood, no mask", Optimizer::kCeres, LikelihoodVariant::kDinemo, false},
      {"Ceres, NeMo likelihood (no mask)", Optimizer::kCeres, LikelihoodVariant::kNemo, false},
  };
  if (adam) {
    variants.push_back({"Adam 300, DINeMo likelihood, mask", Optimizer::kAdam, LikelihoodVariant::kDinemo, true});
    variants.push_back({"Adam 300, DINeMo likelihood, no mask", Optimizer::kAdam, LikelihoodVariant::kDinemo, false});
    variants.push_back({"Adam 300, NeMo likelihood (no mask)", Optimizer::kAdam, LikelihoodVariant::kNemo, false});
  }
  std::printf("Simulated car features: %d images per level, seed %llu, noise %.2f, D = %d, %dx%d maps\n\n", images,
              static_cast<unsigned long long>(so.seed), so.noise, so.features.dim, gen.options().FeatureCamera().height,
              gen.options().FeatureCamera().width);
  for (char lc : levels) {
    const int l = lc - '0';
    if (l < 0 || l > 3) continue;
    std::printf("### L%d\n\n| estimator | Acc@π/6 %% | Acc@π/18 %% | MedErr ° | ms/image |\n|---|---|---|---|---|\n", l);
    for (const auto& v : variants) {
      if (!only.empty() && v.name.find(only) == std::string::npos) continue;
      Row(v.name, Run(gen, v, static_cast<synth::OcclusionLevel>(l), images, threads));
    }
    std::printf("\n");
  }
  if (Arg("knobs", 1) != 0) {
    const Variant v{"Ceres, DINeMo likelihood, mask", Optimizer::kCeres, LikelihoodVariant::kDinemo, true};
    std::printf("### Ambiguity knobs (L0, %s)\n\n| front/back X | left/right Y | Acc@π/6 %% | Acc@π/18 %% | MedErr ° | ms/image |\n"
                "|---|---|---|---|---|---|\n", v.name.c_str());
    for (double X : {0.0, 0.5, 0.9, 1.0}) {
      for (double Y : {0.0, 0.9}) {
        synth::SynthFeatureOptions ko = so;
        ko.features.front_back = X;
        ko.features.left_right = Y;
        const synth::SynthFeatureGenerator kgen(ko);
        const Result r = Run(kgen, v, synth::OcclusionLevel::kL0, images, threads);
        std::printf("| %.1f | %.1f | %.1f | %.1f | %.2f | %.1f |\n", X, Y, 100 * r.acc.acc_pi_6, 100 * r.acc.acc_pi_18,
                    r.acc.median_deg, r.ms);
        std::fflush(stdout);
      }
    }
  }
  return 0;
}
