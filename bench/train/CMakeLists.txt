# Training-throughput and extractor benchmarks. The figures in docs/benchmarks.md come from a
# build with DINEMO_BENCH_NATIVE=ON (-march=native: Eigen's GEMM uses AVX-512/AVX2 + FMA; the
# portable default is SSE2 and about 3x slower on the GEMMs).
option(DINEMO_BENCH_NATIVE "Compile bench_train with -march=native" ON)
dinemo_add_bench(bench_train SOURCES bench_train.cpp)
if(DINEMO_BENCH_NATIVE)
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=native DINEMO_HAVE_MARCH_NATIVE)
  if(DINEMO_HAVE_MARCH_NATIVE)
    # GCC 12 flags Eigen's AVX-512 transposes with a false maybe-uninitialized.
    target_compile_options(bench_train PRIVATE -march=native -Wno-maybe-uninitialized)
  endif()
endif()
