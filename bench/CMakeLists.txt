# Google Benchmark suite: one executable per area; ratios are read side by side in one run.
find_package(benchmark REQUIRED)
# -march=native for the benchmarks that measure Eigen GEMMs (what a deployment compiled for its
# machine gets: AVX2/AVX-512 + FMA instead of the portable SSE2). The figures in
# docs/benchmarks.md say which build they come from.
option(DINEMO_BENCH_NATIVE "Compile the GEMM-bound benchmarks with -march=native" ON)
# HEADER_ONLY: compile the library's definitions into the benchmark itself (with its flags)
# instead of linking the static libraries. NATIVE: -march=native where DINEMO_BENCH_NATIVE is on;
# it implies HEADER_ONLY, since Eigen objects compiled for AVX-512 (64-byte alignment) must not
# cross into code of the portable static libraries (16-byte alignment): the two disagree on
# their layout and on how they are allocated and freed. SMOKE: a --benchmark_filter of cheap
# benchmarks that ctest runs once each as bench_smoke_<name without bench_>, so that a benchmark
# executable that crashes fails the suite of any build that builds the benchmarks
# (DINEMO_TEST_BENCH=1). It times nothing; a benchmark that skips itself (its models absent) makes
# the test SKIPPED.
function(dinemo_add_bench name)
  cmake_parse_arguments(B "HEADER_ONLY;NATIVE" "SMOKE" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${B_SOURCES})
  if(B_HEADER_ONLY OR B_NATIVE)
    target_link_libraries(${name} PRIVATE ${B_LIBS} dinemo::dinemo benchmark::benchmark)
  else()
    target_link_libraries(${name} PRIVATE ${B_LIBS} ${DINEMO_LINK_CORE} benchmark::benchmark)
  endif()
  # tests/: the naive twins that benchmarks time beside the fast paths; bench/: helpers shared by
  # several benchmarks (per_image.hpp, onnx/ort_node.hpp).
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests
                                             ${PROJECT_SOURCE_DIR}/bench)
  target_compile_definitions(${name} PRIVATE DINEMO_DATA_DIR="${DINEMO_DATA_DIR}")
  dinemo_strict_warnings(${name})
  if(B_SMOKE)
    string(REGEX REPLACE "^bench_" "" _short "${name}")
    add_test(NAME bench_smoke_${_short} COMMAND ${name} "--benchmark_filter=${B_SMOKE}" --benchmark_min_time=0.001)
    set_tests_properties(bench_smoke_${_short} PROPERTIES SKIP_REGULAR_EXPRESSION "ERROR OCCURRED"
                         FAIL_REGULAR_EXPRESSION "Failed to match any benchmarks" TIMEOUT 600)
  endif()
  if(B_NATIVE AND DINEMO_BENCH_NATIVE)
    include(CheckCXXCompilerFlag)
    check_cxx_compiler_flag(-march=native DINEMO_HAVE_MARCH_NATIVE)
    if(DINEMO_HAVE_MARCH_NATIVE)
      # GCC 12 with AVX-512 falsely flags Eigen's transposes (maybe-uninitialized) and the
      # ceres::Jet vectors of the pose linearisation (uninitialized).
      target_compile_options(${name} PRIVATE -march=native -Wno-maybe-uninitialized -Wno-uninitialized)
    endif()
  endif()
endfunction()
file(GLOB _bench_dirs CONFIGURE_DEPENDS LIST_DIRECTORIES true "${CMAKE_CURRENT_SOURCE_DIR}/*")
foreach(d IN LISTS _bench_dirs)
  if(IS_DIRECTORY "${d}" AND EXISTS "${d}/CMakeLists.txt")
    add_subdirectory("${d}")
  endif()
endforeach()
