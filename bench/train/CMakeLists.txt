# Training-throughput, pseudo-labelling and extractor benchmarks, built with -march=native when
# DINEMO_BENCH_NATIVE is on (bench/CMakeLists.txt; the portable SSE2 build is about 3x slower on the GEMMs).
dinemo_add_bench(bench_train SOURCES bench_train.cpp)
dinemo_bench_native(bench_train)
