// ThreadPool: Run hands every task out once; RunOnEach runs its function once on each of the
// threads that a Run with as many would use, each on its own thread, the caller's as i = 0.
#include <catch2/catch.hpp>

#include <atomic>
#include <mutex>
#include <set>
#include <thread>
#include <vector>

#include "dinemo/core/thread_pool.hpp"

using dinemo::detail::ThreadPool;

TEST_CASE("ThreadPool::Run runs every task once", "[core][thread_pool]") {
  for (const int threads : {1, 2, 3}) {
    std::vector<std::atomic<int>> ran(50);
    ThreadPool::Instance().Run(50, threads, [&](int t) { ran[static_cast<std::size_t>(t)]++; });
    for (const auto& r : ran) CHECK(r.load() == 1);
  }
}

TEST_CASE("ThreadPool::RunOnEach runs once on each participating thread", "[core][thread_pool]") {
  for (const int threads : {1, 2, 4}) {
    INFO("threads " << threads);
    std::mutex mutex;
    std::vector<std::thread::id> ids(static_cast<std::size_t>(threads));
    std::vector<int> calls(static_cast<std::size_t>(threads), 0);
    const int ran = ThreadPool::Instance().RunOnEach(threads, [&](int i) {
      std::lock_guard<std::mutex> lock(mutex);
      REQUIRE(i >= 0);
      REQUIRE(i < threads);
      ids[static_cast<std::size_t>(i)] = std::this_thread::get_id();
      ++calls[static_cast<std::size_t>(i)];
    });
    CHECK(ran == threads);
    for (const int c : calls) CHECK(c == 1);
    CHECK(ids[0] == std::this_thread::get_id());
    CHECK(std::set<std::thread::id>(ids.begin(), ids.end()).size() == static_cast<std::size_t>(threads));
  }
  // Called from inside a task the pool is busy: only the caller's share runs.
  int inner = 0, inner_ran = 0;
  ThreadPool::Instance().Run(2, 2, [&](int t) {
    if (t == 0) inner_ran = ThreadPool::Instance().RunOnEach(2, [&](int i) { inner += 1 + i; });
  });
  CHECK(inner == 1);
  CHECK(inner_ran == 1);
}
