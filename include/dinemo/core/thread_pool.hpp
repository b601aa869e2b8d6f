#pragma once
/// \file
/// The library's one thread pool (the rasteriser, the part-contrastive loss): workers are
/// created once and reused across calls, so a render of a tiny feature map does not pay a thread
/// spawn.

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace dinemo::detail {

/// Runs `fn(task)` for task in [0, num_tasks) on up to `num_threads` threads (the caller is one of
/// them). Tasks are handed out dynamically. Reentrant calls (from inside a task, or from a second
/// user thread while the pool is busy) run serially on the calling thread, so they never deadlock.
/// Idle workers and a waiting caller poll for kSpin before they block: a frame is three Runs in a
/// row, and a condition-variable wake-up costs tens of µs, a large part of a millisecond frame.
class ThreadPool {
 public:
  ThreadPool() = default;
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;
  ~ThreadPool() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      stop_ = true;
    }
    wake_.notify_all();
    for (auto& w : workers_) w.join();
  }

  static ThreadPool& Instance() {
    static ThreadPool pool;
    return pool;
  }

  /// 0 means hardware concurrency.
  static int Resolve(int num_threads) {
    if (num_threads > 0) return num_threads;
    return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
  }

  static constexpr std::chrono::microseconds kSpin{100};

  template <typename Fn>
  void Run(int num_tasks, int num_threads, Fn&& fn) {
    num_threads = std::min(Resolve(num_threads), num_tasks);
    std::unique_lock<std::mutex> busy(run_mutex_, std::try_to_lock);
    if (num_threads <= 1 || !busy.owns_lock()) {
      for (int t = 0; t < num_tasks; ++t) fn(t);
      return;
    }
    Dispatch(num_tasks, num_threads, /*each=*/false, fn);
  }

  /// Runs `fn(i)` once on each of the `num_threads` threads a Run with that many would use: i = 0
  /// on the caller, i on worker i. Where a thread keeps per-thread state (a kernel's buffers),
  /// this prepares every thread that later Runs may hand tasks to, whichever of them the
  /// scheduling picks. A reentrant call runs fn(0) on the caller only. Returns the number of
  /// threads fn ran on.
  template <typename Fn>
  int RunOnEach(int num_threads, Fn&& fn) {
    num_threads = Resolve(num_threads);
    std::unique_lock<std::mutex> busy(run_mutex_, std::try_to_lock);
    if (num_threads <= 1 || !busy.owns_lock()) {
      fn(0);
      return 1;
    }
    Dispatch(num_threads, num_threads, /*each=*/true, fn);
    return num_threads;
  }

 private:
  // Under run_mutex_: hands `fn` to num_threads − 1 workers and the caller, tasks taken as they
  // free up, or (each) task i run by participant i.
  template <typename Fn>
  void Dispatch(int num_tasks, int num_threads, bool each, Fn& fn) {
    const std::function<void(int)> task = [&fn](int t) { fn(t); };
    {
      std::lock_guard<std::mutex> lock(mutex_);
      while (static_cast<int>(workers_.size()) < num_threads - 1) {
        const int index = static_cast<int>(workers_.size()) + 1;
        workers_.emplace_back([this, index] { WorkerLoop(index); });
      }
      task_ = &task;
      num_tasks_ = num_tasks;
      participants_ = num_threads;
      each_ = each;
      next_.store(0, std::memory_order_relaxed);
      pending_.store(num_threads - 1, std::memory_order_relaxed);
      generation_.fetch_add(1, std::memory_order_release);
    }
    wake_.notify_all();
    if (each) {
      task(0);
    } else {
      Work();
    }
    SpinUntil([this] { return pending_.load(std::memory_order_acquire) == 0; });
    std::unique_lock<std::mutex> lock(mutex_);
    done_.wait(lock, [this] { return pending_.load(std::memory_order_relaxed) == 0; });
    task_ = nullptr;
  }

  void Work() {
    for (int t = next_.fetch_add(1, std::memory_order_relaxed); t < num_tasks_;
         t = next_.fetch_add(1, std::memory_order_relaxed)) {
      (*task_)(t);
    }
  }

  /// Polls `ready` for up to kSpin, yielding the core in between.
  template <typename Ready>
  static void SpinUntil(Ready&& ready) {
    const auto until = std::chrono::steady_clock::now() + kSpin;
    while (!ready() && std::chrono::steady_clock::now() < until) std::this_thread::yield();
  }

  void WorkerLoop(int index) {
    std::uint64_t seen = 0;
    bool each = false;
    for (;;) {
      SpinUntil([&] { return generation_.load(std::memory_order_acquire) != seen; });
      {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] { return stop_ || generation_.load(std::memory_order_relaxed) != seen; });
        if (stop_) return;
        seen = generation_.load(std::memory_order_relaxed);
        if (index >= participants_) continue;
        each = each_;
      }
      if (each) {
        (*task_)(index);
      } else {
        Work();
      }
      {
        std::lock_guard<std::mutex> lock(mutex_);
        pending_.fetch_sub(1, std::memory_order_release);
      }
      done_.notify_one();
    }
  }

  std::mutex run_mutex_;  // one Run at a time
  std::mutex mutex_;
  std::condition_variable wake_, done_;
  std::vector<std::thread> workers_;
  const std::function<void(int)>* task_ = nullptr;
  int num_tasks_ = 0;
  int participants_ = 0;
  bool each_ = false;  // RunOnEach: participant i runs task i
  std::atomic<int> pending_{0};
  std::atomic<int> next_{0};
  std::atomic<std::uint64_t> generation_{0};
  bool stop_ = false;
};

}  // namespace dinemo::detail
