# Training-throughput, pseudo-labelling and extractor benchmarks, built with -march=native when
# DINEMO_BENCH_NATIVE is on (bench/CMakeLists.txt; the portable SSE2 build is about 3x slower on the GEMMs).
dinemo_add_bench(bench_train NATIVE SOURCES bench_train.cpp)
