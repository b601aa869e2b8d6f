#pragma once
// A one-line progress bar on stderr for batch commands (silent when stderr is not a terminal
// unless forced, so logs stay clean).

#include <unistd.h>

#include <chrono>
#include <condition_variable>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <system_error>
#include <thread>

#include "dinemo/io/atomic_file.hpp"
#include "interrupt.hpp"

namespace dinemo::cli {

/// A terminal line is redrawn at most this often.
inline constexpr std::chrono::milliseconds kRedrawEvery{100};
/// One long call (LongCallProgress, ActivityLine) shows nothing until it has run this long.
inline constexpr std::chrono::seconds kQuietCall{1};

class ProgressBar {
 public:
  ProgressBar(std::string label, std::size_t total,
              std::chrono::steady_clock::time_point start = std::chrono::steady_clock::now())
      : label_(std::move(label)), total_(total), tty_(isatty(fileno(stderr)) != 0), start_(start) {}
  ~ProgressBar() { Finish(); }

  /// Also where a long command notices Ctrl-C (interrupt.hpp).
  void Update(std::size_t done) {
    ThrowIfInterrupted();
    done_ = done;
    const bool last = done == total_;
    const auto now = std::chrono::steady_clock::now();
    if (!tty_ && !last) return;
    if (!last && now - last_draw_ < kRedrawEvery) return;
    last_draw_ = now;
    const int width = 30;
    const int filled = total_ ? static_cast<int>(width * done / total_) : width;
    const double s = std::chrono::duration<double>(now - start_).count();
    std::fprintf(stderr, "%s%s [%s%s] %zu/%zu %.1fs", tty_ ? "\r" : "", label_.c_str(),
                 std::string(static_cast<std::size_t>(filled), '#').c_str(),
                 std::string(static_cast<std::size_t>(width - filled), ' ').c_str(), done, total_, s);
    if (!tty_) std::fprintf(stderr, "\n");
    std::fflush(stderr);
  }
  void Finish() {
    if (finished_) return;
    finished_ = true;
    if (tty_) std::fprintf(stderr, "\n");
  }

 private:
  std::string label_;
  std::size_t total_ = 0, done_ = 0;
  bool tty_ = false, finished_ = false;
  std::chrono::steady_clock::time_point start_, last_draw_{};
};

/// A progress callback for the steps of one long call (a backbone's forward pass, called with
/// done = 0 at its start and done = 1 … total after each step): it notices Ctrl-C at every step
/// and draws a bar `label` once the call has run for a second, so short calls stay silent.
inline std::function<void(int, int)> LongCallProgress(std::string label) {
  struct State {
    std::chrono::steady_clock::time_point start;
    std::optional<ProgressBar> bar;
  };
  auto state = std::make_shared<State>();
  return [state, label = std::move(label)](int done, int total) {
    ThrowIfInterrupted();
    const auto now = std::chrono::steady_clock::now();
    if (done == 0) {
      state->bar.reset();
      state->start = now;
      return;
    }
    if (!state->bar) {
      if (now - state->start < kQuietCall) return;
      state->bar.emplace(label, static_cast<std::size_t>(total), state->start);
    }
    state->bar->Update(static_cast<std::size_t>(done));
    if (done == total) state->bar.reset();
  };
}

/// While one call that reports no steps of its own runs (a mesh or image read, an ONNX forward, the
/// classical features), a line "label 2.3s" on stderr, redrawn every kRedrawEvery by a thread of
/// its own once the call has run for `after`; shorter calls stay silent. Without a terminal, one line when the call ends, as the
/// bars print. Ctrl-C is noticed after the call, at the command's next check; a second Ctrl-C ends
/// the process at once (interrupt.hpp).
class ActivityLine {
 public:
  explicit ActivityLine(std::string label, std::chrono::milliseconds after = kQuietCall)
      : label_(std::move(label)),
        tty_(isatty(fileno(stderr)) != 0),
        start_(std::chrono::steady_clock::now()),
        after_(after) {
    if (tty_) ticker_ = std::thread([this] { Tick(); });
  }
  ~ActivityLine() {
    {
      std::lock_guard lock(mutex_);
      done_ = true;
    }
    wake_.notify_all();
    if (ticker_.joinable()) ticker_.join();
    const double s = Seconds();
    if (drawn_) {
      std::fprintf(stderr, "\r%s %.1fs\n", label_.c_str(), s);
    } else if (!tty_ && std::chrono::duration<double>(after_).count() <= s) {
      std::fprintf(stderr, "%s %.1fs\n", label_.c_str(), s);
    }
    std::fflush(stderr);
  }
  ActivityLine(const ActivityLine&) = delete;
  ActivityLine& operator=(const ActivityLine&) = delete;

 private:
  double Seconds() const { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count(); }
  void Tick() {
    std::unique_lock lock(mutex_);
    if (wake_.wait_for(lock, after_, [this] { return done_; })) return;
    do {
      std::fprintf(stderr, "\r%s %.1fs", label_.c_str(), Seconds());
      std::fflush(stderr);
      drawn_ = true;
    } while (!wake_.wait_for(lock, kRedrawEvery, [this] { return done_; }));
  }

  std::string label_;
  bool tty_ = false;
  std::chrono::steady_clock::time_point start_;
  std::chrono::milliseconds after_{};
  std::mutex mutex_;
  std::condition_variable wake_;
  bool done_ = false;
  bool drawn_ = false;  // written by the ticker, read after it has joined
  std::thread ticker_;
};

/// `call()` under an ActivityLine `label`; returns what it returns.
template <typename Call>
decltype(auto) WithActivity(std::string label, Call&& call) {
  ActivityLine line(std::move(label));
  return std::forward<Call>(call)();
}

/// Runs `write(folder, progress)` into a staging folder beside `out` (io::WriteFolderAtomic),
/// with `progress(done, total)` drawing a bar `label` (and throwing on Ctrl-C), then puts it in
/// the place of `out`, which the caller has checked
/// (io::CheckOutputFolder). If `write` throws, the staging folder is removed and `out` is as it
/// was: no partial dataset under the output's name, and a --force run that fails loses nothing.
template <typename Write>
auto WriteFolderStaged(const std::filesystem::path& out, const std::string& label, Write&& write) {
  std::optional<ProgressBar> bar;
  const auto progress = [&](std::size_t done, std::size_t total) {
    if (!bar) bar.emplace(label, total);
    bar->Update(done);
  };
  std::optional<decltype(write(out, progress))> result;
  dinemo::io::WriteFolderAtomic(out, [&](const std::filesystem::path& staging) {
    result.emplace(write(staging, progress));
    if (bar) bar->Finish();
  });
  return std::move(*result);
}

}  // namespace dinemo::cli
