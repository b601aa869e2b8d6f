# ONNX backbones and segmenters (dinemo::onnx, OpenCV DNN). A fixture writes the small seeded
# models with PyTorch (tests/onnx/make_models.py); onnxruntime-node is the independent oracle.
if(NOT TARGET dinemo::onnx)
  add_test(NAME onnx_skipped COMMAND sh -c
    "echo '*** SKIPPED: dinemo::onnx is not built (OpenCV core/imgproc/dnn not found: apt-get install libopencv-dev); the ONNX tests did not run ***'; exit 77")
  set_tests_properties(onnx_skipped PROPERTIES SKIP_RETURN_CODE 77)
  return()
endif()

set(_models "${CMAKE_CURRENT_BINARY_DIR}/models")
add_test(NAME onnx_models
  COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/make_models.py ${_models})
set_tests_properties(onnx_models PROPERTIES FIXTURES_SETUP dinemo_onnx_models SKIP_RETURN_CODE 77
  TIMEOUT 300)

# onnxruntime-node: the npm folder of tests/oracles/package.json (DINEMO_NODE_ORACLES_DIR and its
# fixture, when the build defines them), else DINEMO_ORT_NODE_MODULES given by hand.
find_program(DINEMO_NODE_EXECUTABLE node)
set(DINEMO_ORT_NODE_MODULES "" CACHE PATH "node_modules folder holding onnxruntime-node (optional)")
set(_ort_modules "${DINEMO_ORT_NODE_MODULES}")
if(NOT _ort_modules AND DINEMO_NODE_ORACLES_DIR)
  set(_ort_modules "${DINEMO_NODE_ORACLES_DIR}/node_modules")
  # The model fixture pulls in npm's, so every test needing the models also gets onnxruntime
  # (one fixture name per test: catch_discover_tests cannot pass a list-valued property).
  if(DINEMO_NODE_ORACLES_FIXTURE)
    set_tests_properties(onnx_models PROPERTIES FIXTURES_REQUIRED ${DINEMO_NODE_ORACLES_FIXTURE})
  endif()
endif()

add_executable(test_onnx test_onnx_extractor.cpp test_onnx_segmenter.cpp)
target_link_libraries(test_onnx PRIVATE ${DINEMO_LINK_CORE} dinemo::onnx dinemo_catch_main)
dinemo_strict_warnings(test_onnx)
dinemo_unity_build(test_onnx)
# Locations as compile definitions (environment variables of the same names override them):
# catch_discover_tests cannot pass a list-valued ENVIRONMENT next to other properties.
target_compile_definitions(test_onnx PRIVATE
  DINEMO_ONNX_MODELS_DEFAULT="${_models}"
  DINEMO_NODE_DEFAULT="${DINEMO_NODE_EXECUTABLE}"
  DINEMO_ORT_NODE_PATH_DEFAULT="${_ort_modules}")
catch_discover_tests(test_onnx WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
  PROPERTIES
    ENVIRONMENT "DINEMO_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp"
    FIXTURES_REQUIRED dinemo_onnx_models
    LABELS onnx
    SKIP_REGULAR_EXPRESSION "${DINEMO_SKIP_REGEX}")

# The export script's PyTorch side: official key layout, checkpoint loading, positional resize.
add_test(NAME onnx_export_script COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_export_script.py)
set_tests_properties(onnx_export_script PROPERTIES SKIP_RETURN_CODE 77 LABELS onnx TIMEOUT 300)
