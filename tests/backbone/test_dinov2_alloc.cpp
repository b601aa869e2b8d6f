// Dinov2Model::Forward allocates nothing after the first call at a size: its buffers and the
// resized positional table are kept. Counted by replacing the global operator new in this test
// executable (the count is only read around the calls under test).
#include <catch2/catch.hpp>

#include <atomic>
#include <cstdlib>
#include <new>

#include "dinemo/backbone/dinov2.hpp"
#include "torch_oracle.hpp"

namespace {
std::atomic<long> g_allocations{0};
}  // namespace

// These operators pair malloc with free by construction; GCC's -Wmismatched-new-delete, seeing
// free inside a delete that it matches against inlined new-expressions, does not know that.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
void* operator new(std::size_t n) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(n ? n : 1)) return p;
  throw std::bad_alloc();
}
// The nothrow forms too: everything the plain delete frees must come from malloc (ASan checks).
void* operator new(std::size_t n, const std::nothrow_t&) noexcept {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(n ? n : 1);
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }

TEST_CASE("DINOv2 forward allocates nothing after the first call", "[backbone][dinov2]") {
  if (!dinemo::test::HaveTorch("the allocation test")) return;
  const auto dir = dinemo::test::ScratchDir("dinov2_alloc");
  dinemo::test::RunOracle("torch_dinov2.py", dinemo::test::Quoted(dir) + " --registers 4 --no-outputs");
  dinemo::backbone::Dinov2Model model(dinemo::backbone::ReadCheckpoint((dir / "model.pth").string()), 2, "model.pth");
  const int h = 98, w = 182;
  std::vector<float> in(3 * h * w, 0.25f), out(static_cast<std::size_t>(h / 14) * (w / 14) * 128);
  const int blocks[] = {1, 0};
  for (const int threads : {1, 2}) {
    INFO("threads " << threads);
    model.Forward(in, h, w, blocks, threads, out);
    const long before = g_allocations.load();
    model.Forward(in, h, w, blocks, threads, out);
    model.Forward(in, h, w, blocks, threads, out);
    CHECK(g_allocations.load() - before == 0);
  }
}
