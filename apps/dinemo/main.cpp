// dinemo: command-line front end. Every error ends as one line on stderr and exit code 1.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <charconv>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <iostream>
#include <string>
#include <string_view>
#include <vector>

#include "cli_util.hpp"
#include "command.hpp"
#include "interrupt.hpp"
#include "dinemo/core/dot.hpp"
#include "dinemo/core/error.hpp"
#include "dinemo/io/limits.hpp"

#if __has_include(<glog/logging.h>)
#include <glog/logging.h>
#endif

namespace {

// Levenshtein distance, for the "did you mean" of a mistyped command.
std::size_t EditDistance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t up = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diagonal + (a[i - 1] == b[j - 1] ? 0 : 1)});
      diagonal = up;
    }
  }
  return row[b.size()];
}

// Whether what was printed reached standard output's destination (a full disk or a closed pipe
// is an error, not a silent success).
bool StdoutWritten() {
  std::cout.flush();
  return std::cout.good() && std::fflush(stdout) == 0 && !std::ferror(stdout);
}
constexpr const char* kStdoutFailed = "cannot write standard output (disk full, or the reader went away)";

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"dinemo: neural mesh models for category-level 3D pose estimation"};
  app.require_subcommand(1);
  // The dot kernel too: the estimates differ between kernels by float rounding.
  app.set_version_flag("--version", [] {
    return "dinemo 0.1.0 (feature dots: " + std::string(dinemo::ToString(dinemo::ActiveDotKernel())) + ")";
  });
  // --reader-limit NAME=N: the readers' limits of docs/formats.md, set before any command reads
  // a file (the root's parse-complete callback runs before the command's). Commands fall
  // through to the root, so it may also follow the command's name.
  app.fallthrough();
  std::vector<std::string> limits;
  std::string limit_names;
  for (const auto& f : dinemo::io::InputLimitFields())
    limit_names += "\n    " + std::string(f.name) + " = " + std::to_string(dinemo::io::InputLimits{}.*f.field) + ": " +
                   std::string(f.description);
  app.add_option("--reader-limit", limits,
                 "Change a limit of the file readers, NAME=N (repeatable); the limits and their defaults:" + limit_names)
      ->type_name("NAME=N");
  app.parse_complete_callback([&limits] {
    for (const std::string& item : limits) {
      const auto eq = item.find('=');
      DINEMO_CHECK(eq != std::string::npos, "--reader-limit: expected NAME=N, got '", item, "'");
      const std::string value = item.substr(eq + 1);
      std::uint64_t n = 0;
      const auto [end, ec] = std::from_chars(value.data(), value.data() + value.size(), n);
      DINEMO_CHECK(ec == std::errc() && end == value.data() + value.size(), "--reader-limit ", item.substr(0, eq),
                   ": expected a positive integer, got '", value, "'");
      dinemo::io::SetInputLimit(std::string_view(item).substr(0, eq), n);
    }
  });
  auto& commands = dinemo::cli::Registry();
  std::sort(commands.begin(), commands.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  for (const auto& c : commands) c.setup(*app.add_subcommand(c.name, c.description));
  // A first argument that is no option and no command is a mistyped command: say so, with the
  // nearest command's name, rather than CLI11's "A subcommand is required".
  if (argc > 1 && argv[1][0] != '-') {
    const std::string_view word = argv[1];
    const auto nearest = std::min_element(commands.begin(), commands.end(), [&](const auto& a, const auto& b) {
      return EditDistance(word, a.name) < EditDistance(word, b.name);
    });
    if (nearest != commands.end() && nearest->name != word) {
      std::cerr << "dinemo: error: unknown command '" << word << "'";
      if (EditDistance(word, nearest->name) <= 2) std::cerr << " (did you mean '" << nearest->name << "'?)";
      std::cerr << "; `dinemo --help` lists the commands\n";
      return 1;
    }
  }
  // A command-line error is one line, like every other error: CLI11's own format adds a second
  // ("Run with --help for more information.").
  app.failure_message([](const CLI::App* top, const CLI::Error& e) {
    std::string help = "dinemo --help";
    for (const CLI::App* sub : top->get_subcommands()) help = "dinemo " + sub->get_name() + " --help";
    return "dinemo: error: " + std::string(e.what()) + " (`" + help + "` lists the options)\n";
  });
  dinemo::cli::InstallInterruptHandlers();
#if __has_include(<glog/logging.h>)
  // Ceres logs through glog. Its warnings (a BFGS numerical failure, say) are not the user's
  // business; fatal checks still print. Nothing is written to log files. GLOG_minloglevel
  // in the environment still chooses.
  FLAGS_logtostderr = true;
  if (std::getenv("GLOG_minloglevel") == nullptr) FLAGS_minloglevel = google::GLOG_ERROR;
  google::InitGoogleLogging(argv[0]);
#endif
  try {
    app.parse(argc, argv);
    // What a command printed must have reached its destination: a full disk or a closed pipe
    // on standard output is an error, not a silent success.
    DINEMO_CHECK(StdoutWritten(), kStdoutFailed);
    dinemo::cli::PrintReplacedOutputs();
  } catch (const CLI::ParseError& e) {
    const int rc = app.exit(e);  // --help and --version end here too, with 0
    if (rc == 0 && !StdoutWritten()) {
      std::cerr << "dinemo: error: " << kStdoutFailed << "\n";
      return 1;
    }
    return rc;
  } catch (const dinemo::Error& e) {
    std::cerr << "dinemo: error: " << e.what() << "\n";
    return dinemo::cli::g_interrupt_signal != 0 ? 128 + dinemo::cli::g_interrupt_signal : 1;
  } catch (const std::exception& e) {
    std::cerr << "dinemo: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
