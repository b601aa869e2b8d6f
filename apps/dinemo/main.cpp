// dinemo: command-line front end. Every error ends as one line on stderr and exit code 1.
#include <CLI/CLI.hpp>

#include <algorithm>
#include <cstdio>
#include <exception>
#include <iostream>

#include "command.hpp"
#include "dinemo/core/error.hpp"

int main(int argc, char** argv) {
  CLI::App app{"dinemo: neural mesh models for category-level 3D pose estimation"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "dinemo 0.1.0");
  auto& commands = dinemo::cli::Registry();
  std::sort(commands.begin(), commands.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  for (const auto& c : commands) c.setup(*app.add_subcommand(c.name, c.description));
  try {
    app.parse(argc, argv);
    // What a command printed must have reached its destination: a full disk or a closed pipe
    // on standard output is an error, not a silent success.
    std::cout.flush();
    DINEMO_CHECK(std::cout.good() && std::fflush(stdout) == 0 && !std::ferror(stdout),
                 "cannot write standard output (disk full, or the reader went away)");
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const dinemo::Error& e) {
    std::cerr << "dinemo: error: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "dinemo: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
