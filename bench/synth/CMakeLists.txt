dinemo_add_bench(bench_synth SOURCES bench_synth.cpp SMOKE "BM_FeatureSample/128/0|BM_CarSample/128/0")
