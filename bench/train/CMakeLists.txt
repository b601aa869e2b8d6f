# Training-throughput, pseudo-labelling and extractor benchmarks, built with -march=native when
# DINEMO_BENCH_NATIVE is on (bench/CMakeLists.txt; the portable SSE2 build is about 3x slower on the GEMMs).
dinemo_add_bench(bench_train NATIVE SOURCES bench_train.cpp
                 SMOKE "BM_TrainStepAdam/K:512/threads:2/head:0|BM_TrainStepMomentum/K:2560/threads:1|BM_ClassicalExtractor/")
