# OpenCV DNN vs onnxruntime-node on the same ViT-S/14 files (224², 448²; 1 and 2 threads), and
# the preprocessing fast path vs its naive twin. The ONNX files are generated into the build tree
# on demand (never committed, never part of the default build: they need PyTorch and ~10 s each):
#   cmake --build <build> --target dinemo_bench_onnx_models && <build>/bench/onnx/bench_onnx
if(NOT TARGET dinemo::onnx)
  return()
endif()
set(_models "${CMAKE_CURRENT_BINARY_DIR}/models")
add_custom_command(
  OUTPUT "${_models}/vits14_224x224.onnx" "${_models}/vits14_448x448.onnx"
  COMMAND /usr/bin/python3 "${PROJECT_SOURCE_DIR}/scripts/export_dinov2_onnx.py" --out-dir "${_models}"
          --arch vits14 --size 224 --size 448 --reference --seed 0
  DEPENDS "${PROJECT_SOURCE_DIR}/scripts/export_dinov2_onnx.py"
  COMMENT "Exporting seeded ViT-S/14 at 224 and 448 for bench_onnx" VERBATIM)
add_custom_target(dinemo_bench_onnx_models
  DEPENDS "${_models}/vits14_224x224.onnx" "${_models}/vits14_448x448.onnx")

find_program(DINEMO_NODE_EXECUTABLE node)
set(DINEMO_ORT_NODE_MODULES "" CACHE PATH "node_modules folder holding onnxruntime-node (optional)")
set(_ort_modules "${DINEMO_ORT_NODE_MODULES}")
if(NOT _ort_modules AND DINEMO_NODE_ORACLES_DIR)
  set(_ort_modules "${DINEMO_NODE_ORACLES_DIR}/node_modules")
endif()
dinemo_add_bench(bench_onnx SOURCES bench_onnx.cpp LIBS dinemo::onnx SMOKE "BM_Preprocess")
if(TARGET dinemo::ceres)
  target_link_libraries(bench_onnx PRIVATE ${DINEMO_LINK_CERES})
  target_compile_definitions(bench_onnx PRIVATE DINEMO_BENCH_WITH_CERES=1)
endif()
target_compile_definitions(bench_onnx PRIVATE
  DINEMO_BENCH_ONNX_MODELS="${_models}"
  DINEMO_NODE_DEFAULT="${DINEMO_NODE_EXECUTABLE}"
  DINEMO_ORT_NODE_PATH_DEFAULT="${_ort_modules}"
  DINEMO_ORT_SCRIPT="${PROJECT_SOURCE_DIR}/tests/oracles/ort_run.js")
