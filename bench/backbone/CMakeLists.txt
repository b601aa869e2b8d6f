# TfjsCnnExtractor on nsfwjs' MobileNetV2 (scripts/fetch_models) at the project's image sizes
# (SynthCars 336×128, NeMo's PASCAL3D+ crops 672×256), 1 and 2 threads:
#   scripts/fetch_models && <build>/bench/backbone/bench_backbone
if(NOT TARGET dinemo::backbone)
  return()
endif()
dinemo_add_bench(bench_backbone SOURCES bench_backbone.cpp LIBS dinemo::backbone
                 SMOKE "BM_TfjsCnnExtract/width:336/layers:1/threads:2")
target_compile_definitions(bench_backbone PRIVATE
  DINEMO_BENCH_BACKBONE_MODEL="${PROJECT_SOURCE_DIR}/build/models/mobilenet_v2/model.json")

# The native DINOv2 forward against OpenCV DNN and onnxruntime-node on the same weights: seeded
# ViT-S/14 and ViT-B/14 checkpoints (tests/oracles/torch_dinov2.py) and their ONNX files
# (scripts/export_dinov2_onnx.py --checkpoint), generated on demand (they need PyTorch):
#   cmake --build <build> --target dinemo_bench_dinov2_models && <build>/bench/backbone/bench_dinov2
set(_dinov2 "${CMAKE_CURRENT_BINARY_DIR}/dinov2")
set(_dinov2_files "")
foreach(_arch IN ITEMS "vits14 384 6" "vitb14 768 12")
  separate_arguments(_a UNIX_COMMAND "${_arch}")
  list(GET _a 0 _name)
  list(GET _a 1 _dim)
  list(GET _a 2 _heads)
  add_custom_command(
    OUTPUT "${_dinov2}/${_name}.pth" "${_dinov2}/${_name}_224x224.onnx" "${_dinov2}/${_name}_252x672.onnx"
    COMMAND /usr/bin/python3 "${PROJECT_SOURCE_DIR}/tests/oracles/torch_dinov2.py" "${_dinov2}/${_name}"
            --embed-dim ${_dim} --depth 12 --heads ${_heads} --seed 0 --no-outputs
    COMMAND ${CMAKE_COMMAND} -E copy "${_dinov2}/${_name}/model.pth" "${_dinov2}/${_name}.pth"
    COMMAND /usr/bin/python3 "${PROJECT_SOURCE_DIR}/scripts/export_dinov2_onnx.py" --checkpoint "${_dinov2}/${_name}.pth"
            --out-dir "${_dinov2}" --name ${_name} --size 224 --size 252x672
    DEPENDS "${PROJECT_SOURCE_DIR}/scripts/export_dinov2_onnx.py" "${PROJECT_SOURCE_DIR}/tests/oracles/torch_dinov2.py"
    COMMENT "Seeded ${_name} checkpoint and its ONNX files for bench_dinov2" VERBATIM)
  list(APPEND _dinov2_files "${_dinov2}/${_name}.pth" "${_dinov2}/${_name}_224x224.onnx"
       "${_dinov2}/${_name}_252x672.onnx")
endforeach()
add_custom_target(dinemo_bench_dinov2_models DEPENDS ${_dinov2_files})
dinemo_add_bench(bench_dinov2 SOURCES bench_dinov2.cpp LIBS dinemo::backbone SMOKE "BM_GemmRate/m:257/n:257")
target_compile_definitions(bench_dinov2 PRIVATE DINEMO_BENCH_DINOV2_MODELS="${_dinov2}")
if(TARGET dinemo::onnx)
  # onnxruntime-node as in bench/onnx: DINEMO_ORT_NODE_MODULES, else the tests' npm folder.
  find_program(DINEMO_NODE_EXECUTABLE node)
  set(_ort_modules "${DINEMO_ORT_NODE_MODULES}")
  if(NOT _ort_modules AND DINEMO_NODE_ORACLES_DIR)
    set(_ort_modules "${DINEMO_NODE_ORACLES_DIR}/node_modules")
  endif()
  target_link_libraries(bench_dinov2 PRIVATE dinemo::onnx)
  target_compile_definitions(bench_dinov2 PRIVATE DINEMO_BENCH_WITH_ONNX=1
    DINEMO_NODE_DEFAULT="${DINEMO_NODE_EXECUTABLE}"
    DINEMO_ORT_NODE_PATH_DEFAULT="${_ort_modules}"
    DINEMO_ORT_SCRIPT="${PROJECT_SOURCE_DIR}/tests/oracles/ort_run.js")
endif()
if(TARGET dinemo::ceres)  # image → features → pose
  target_link_libraries(bench_dinov2 PRIVATE ${DINEMO_LINK_CERES})
  target_compile_definitions(bench_dinov2 PRIVATE DINEMO_BENCH_WITH_CERES=1)
endif()
