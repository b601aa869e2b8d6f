# TfjsCnnExtractor on nsfwjs' MobileNetV2 (scripts/fetch_models) at the project's image sizes
# (SynthCars 336×128, NeMo's PASCAL3D+ crops 672×256), 1 and 2 threads:
#   scripts/fetch_models && <build>/bench/backbone/bench_backbone
if(NOT TARGET dinemo::backbone)
  return()
endif()
dinemo_add_bench(bench_backbone SOURCES bench_backbone.cpp LIBS dinemo::backbone)
target_compile_definitions(bench_backbone PRIVATE
  DINEMO_BENCH_BACKBONE_MODEL="${PROJECT_SOURCE_DIR}/build/models/mobilenet_v2/model.json")
