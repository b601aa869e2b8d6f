// The CLI's progress helpers (apps/dinemo/progress.hpp): what reaches stderr with and without a
// terminal, and where Ctrl-C is noticed.
#include <catch2/catch.hpp>

#include <fcntl.h>
#include <stdlib.h>
#include <unistd.h>

#include <chrono>
#include <csignal>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

#include "dinemo/core/error.hpp"
#include "progress.hpp"
#include "test_support.hpp"

namespace {

using namespace std::chrono_literals;
using Catch::Matchers::Contains;

// Points stderr (fd 2) at `fd` for the object's lifetime.
class StderrTo {
 public:
  explicit StderrTo(int fd) : saved_(dup(2)) {
    std::fflush(stderr);
    REQUIRE(dup2(fd, 2) == 2);
  }
  ~StderrTo() {
    std::fflush(stderr);
    dup2(saved_, 2);
    close(saved_);
  }

 private:
  int saved_;
};

// What `run` writes to stderr when stderr is a regular file.
template <typename Run>
std::string StderrOfFile(Run&& run) {
  const auto path = dinemo::test::ScratchDir("cli_progress") / "stderr.txt";
  const int fd = open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  REQUIRE(fd >= 0);
  {
    StderrTo redirect(fd);
    run();
  }
  close(fd);
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// What `run` writes to stderr when stderr is a terminal (a pseudo-terminal's slave side).
template <typename Run>
std::string StderrOfTerminal(Run&& run) {
  const int master = posix_openpt(O_RDWR | O_NOCTTY);
  REQUIRE(master >= 0);
  REQUIRE(grantpt(master) == 0);
  REQUIRE(unlockpt(master) == 0);
  const int slave = open(ptsname(master), O_RDWR | O_NOCTTY);
  REQUIRE(slave >= 0);
  {
    StderrTo redirect(slave);
    REQUIRE(isatty(2) == 1);
    run();
  }
  close(slave);
  fcntl(master, F_SETFL, O_NONBLOCK);
  std::string out;
  char buf[4096];
  for (ssize_t n; (n = read(master, buf, sizeof buf)) > 0;) out.append(buf, static_cast<std::size_t>(n));
  close(master);
  return out;
}

std::size_t Count(const std::string& text, const std::string& what) {
  std::size_t n = 0;
  for (auto p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

}  // namespace

TEST_CASE("cli: an ActivityLine is silent for a short call and prints one line after a long one", "[cli]") {
  CHECK(StderrOfFile([] { dinemo::cli::ActivityLine line("reading x.glb", 1s); }).empty());
  const std::string long_call = StderrOfFile([] {
    dinemo::cli::ActivityLine line("reading x.glb", 50ms);
    std::this_thread::sleep_for(300ms);
  });
  // One line, the label and the seconds: "reading x.glb 0.3s".
  CHECK(Count(long_call, "\n") == 1);
  CHECK(long_call.rfind("reading x.glb 0.", 0) == 0);
  CHECK(long_call.find('\r') == std::string::npos);
}

TEST_CASE("cli: on a terminal an ActivityLine redraws itself while the call runs", "[cli]") {
  CHECK(StderrOfTerminal([] { dinemo::cli::ActivityLine line("onnx forward", 1s); }).empty());
  const std::string out = StderrOfTerminal([] {
    dinemo::cli::ActivityLine line("onnx forward", 50ms);
    std::this_thread::sleep_for(450ms);
  });
  // Drawn every 100 ms from 50 ms on, then the final line.
  CHECK(Count(out, "\ronnx forward ") >= 3);
  CHECK(Count(out, "\n") == 1);
  const int result = dinemo::cli::WithActivity("x", [] { return 7; });
  CHECK(result == 7);
}

TEST_CASE("cli: LongCallProgress stays silent under a second and notices Ctrl-C at every step", "[cli]") {
  const auto progress = dinemo::cli::LongCallProgress("dinov2 forward");
  CHECK(StderrOfTerminal([&] {
          for (int i = 0; i <= 3; ++i) progress(i, 3);
        }).empty());
  dinemo::cli::g_interrupt_signal = SIGINT;
  CHECK_THROWS_WITH(progress(1, 3), Contains("interrupted by signal 2"));
  dinemo::cli::g_interrupt_signal = 0;
  // A pass that runs past a second draws the bar.
  const std::string out = StderrOfTerminal([&] {
    progress(0, 2);
    std::this_thread::sleep_for(1100ms);
    progress(1, 2);
    progress(2, 2);
  });
  CHECK(Count(out, "dinov2 forward [") >= 1);
  CHECK_THAT(out, Contains("2/2"));
}
