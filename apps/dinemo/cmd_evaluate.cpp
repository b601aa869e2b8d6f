// dinemo evaluate: Acc@pi/6, Acc@pi/18, MedErr and the symmetric flips per occlusion level, CSVs and
// a gnuplot plot.
#include <iomanip>
#include <iostream>
#include <map>
#include <sstream>

#include "cli_util.hpp"
#include "command.hpp"
#include "dinemo/eval/pose_evaluation.hpp"
#include "dinemo/io/atomic_file.hpp"
#include "dinemo/io/predictions_io.hpp"

// A named namespace per command: the CLI builds as one unity TU.
namespace dinemo::cli::cmd_evaluate {
namespace fs = std::filesystem;

struct Args {
  std::string predictions, annotations, out;
  int level = 0;
  bool no_plot = false;
};

std::string Table(const dinemo::PoseEvaluation& ev) {
  std::ostringstream os;
  os << std::fixed << std::setprecision(1);
  os << "| level | images | Acc@pi/6 | Acc@pi/18 | MedErr (deg) | failed | front/back % | left/right % | both % |\n"
     << "|---|---|---|---|---|---|---|---|---|\n";
  const auto row = [&](const std::string& name, const dinemo::PoseAccuracy& a, const dinemo::ConfusionShares& c) {
    os << "| " << name << " | " << a.count << " | " << 100 * a.acc_pi_6 << " | " << 100 * a.acc_pi_18 << " | "
       << a.median_deg << " | " << a.failed << " | " << 100 * c.front_back << " | " << 100 * c.left_right << " | "
       << 100 * c.front_back_left_right << " |\n";
  };
  for (const auto& [level, acc] : ev.per_level)
    row("L" + std::to_string(level), acc, ev.confusion_per_level.at(level));
  row("all", ev.overall, ev.confusion_overall);
  return os.str();
}

void Run(const Args& a) {
  const auto gt = dinemo::io::ReadGroundTruth(a.annotations, a.level);
  const auto preds = dinemo::io::ReadPredictions(a.predictions);
  std::vector<dinemo::PoseRecord> pred_records;
  for (const auto& p : preds) pred_records.push_back(p.ToPoseRecord());
  const auto ev = dinemo::EvaluatePoses(gt, pred_records);
  const std::string table = Table(ev);
  std::cout << table;
  if (ev.missing) std::cout << ev.missing << " image(s) had no prediction and count as failed\n";
  // Estimates that estimate flagged (the inputs did not determine the pose) are scored as they
  // are, and counted here so that a score is never read without them.
  std::map<std::string, int> flagged;
  for (const auto& p : preds)
    if (p.status != "ok") ++flagged[p.status];
  std::string flagged_note;
  if (!flagged.empty()) {
    int n = 0;
    std::string kinds;
    for (const auto& [status, count] : flagged) {
      n += count;
      kinds += (kinds.empty() ? "" : ", ") + status + ": " + std::to_string(count);
    }
    flagged_note = std::to_string(n) + " prediction(s) were flagged by estimate (" + kinds + ") and are scored as estimated\n";
    std::cout << flagged_note;
  }
  if (a.out.empty()) return;

  const fs::path dir(a.out);
  fs::create_directories(dir);
  dinemo::io::WriteFileAtomic(dir / "metrics.md", table + (flagged_note.empty() ? "" : "\n" + flagged_note));
  std::ostringstream metrics;
  metrics << "level,images,acc_pi_6,acc_pi_18,median_deg,failed,front_back,left_right,front_back_left_right\n";
  const auto csv_row = [&](const std::string& name, const dinemo::PoseAccuracy& acc,
                           const dinemo::ConfusionShares& c) {
    metrics << name << "," << acc.count << "," << acc.acc_pi_6 << "," << acc.acc_pi_18 << "," << acc.median_deg
            << "," << acc.failed << "," << c.front_back << "," << c.left_right << "," << c.front_back_left_right
            << "\n";
  };
  for (const auto& [level, acc] : ev.per_level)
    csv_row("L" + std::to_string(level), acc, ev.confusion_per_level.at(level));
  csv_row("all", ev.overall, ev.confusion_overall);
  dinemo::io::WriteFileAtomic(dir / "metrics.csv", metrics.str());

  // Accuracy against threshold, one column per level, for the plot.
  std::vector<double> thresholds;
  for (int t = 0; t <= 90; ++t) thresholds.push_back(t);
  std::ostringstream curve;
  curve << "threshold_deg";
  std::vector<std::vector<double>> columns;
  for (const auto& [level, acc] : ev.per_level) {
    curve << ",L" << level;
    std::vector<double> errs;
    for (std::size_t i = 0; i < ev.errors.size(); ++i)
      if (ev.levels[i] == level) errs.push_back(ev.errors[i]);
    columns.push_back(dinemo::AccuracyCurve(errs, thresholds));
  }
  curve << "\n";
  for (std::size_t t = 0; t < thresholds.size(); ++t) {
    curve << thresholds[t];
    for (const auto& c : columns) curve << "," << c[t];
    curve << "\n";
  }
  const fs::path csv = dir / "accuracy_curve.csv";
  dinemo::io::WriteFileAtomic(csv, curve.str());
  if (a.no_plot) return;
  const fs::path png = dir / "accuracy.png";
  std::ostringstream script;
  script << "set datafile separator ','; set key bottom right; set grid;"
         << "set xlabel 'rotation error threshold (degrees)'; set ylabel 'accuracy';"
         << "set yrange [0:1]; set xrange [0:90];"
         << "set arrow from 30,0 to 30,1 nohead dt 2; set arrow from 10,0 to 10,1 nohead dt 2;"
         << "plot for [c=2:" << (columns.size() + 1) << "] " << dinemo::cli::GnuplotQuoted(csv)
         << " using 1:c with lines lw 2 title columnheader(c)";
  dinemo::cli::GnuplotPng(png, script.str());
  std::cout << "wrote " << (dir / "metrics.csv").string() << ", " << csv.string() << ", " << png.string() << "\n";
}

void Setup(CLI::App& sub) {
  auto a = std::make_shared<Args>();
  sub.add_option("--predictions", a->predictions, "predictions.jsonl from dinemo estimate")
      ->required()
      ->check(dinemo::cli::kInputFile);
  sub.add_option("--annotations", a->annotations,
                 "annotations.jsonl, a dataset folder, or a folder of PASCAL3D+ .mat / NeMo .npz / .json files")
      ->required()
      ->check(CLI::ExistingPath);
  sub.add_option("--level", a->level, "Occlusion level of .mat/.npz/.json annotations")->check(CLI::Range(0, 3));
  sub.add_option("--out", a->out,
                 "Folder (created if absent) for metrics.md, metrics.csv, accuracy_curve.csv and accuracy.png; "
                 "these files are replaced, others are kept");
  sub.add_flag("--no-plot", a->no_plot, "Do not draw accuracy.png");
  sub.callback([a] { Run(*a); });
}

const dinemo::cli::Registrar kRegistrar{"evaluate",
                                        "Score predictions: Acc@pi/6, Acc@pi/18, MedErr and flips per level",
                                        &Setup};
}  // namespace dinemo::cli::cmd_evaluate
