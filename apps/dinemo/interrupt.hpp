#pragma once
// Ctrl-C and SIGTERM end a command cleanly: the first signal is recorded and the command stops at
// its next check (every progress-bar update, and between the files a command writes), unwinding so
// that staging folders and temporaries are removed; main then exits with 128 + the signal. A
// second signal kills at once (the default action is restored).

#include <csignal>

#include "dinemo/core/error.hpp"

namespace dinemo::cli {

inline volatile std::sig_atomic_t g_interrupt_signal = 0;

extern "C" inline void OnInterrupt(int signal) {
  g_interrupt_signal = signal;
  std::signal(signal, SIG_DFL);
}

inline void InstallInterruptHandlers() {
  std::signal(SIGINT, OnInterrupt);
  std::signal(SIGTERM, OnInterrupt);
}

/// Throws dinemo::Error once a signal has arrived.
inline void ThrowIfInterrupted() {
  if (g_interrupt_signal != 0)
    Fail("interrupted by signal ", static_cast<int>(g_interrupt_signal), "; partial outputs were removed");
}

}  // namespace dinemo::cli
