dinemo_add_bench(bench_synth SOURCES bench_synth.cpp)
