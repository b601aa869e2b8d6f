# backbone/: the TF.js layers reader, the native CNN forward and TfjsCnnExtractor. The MobileNetV2
# tests need the model scripts/fetch_models writes (a fixture runs it into the build tree) and the
# pure-JS TensorFlow.js of tests/oracles/package.json as the oracle; without either they skip.
if(NOT TARGET dinemo::backbone)
  add_test(NAME backbone_skipped COMMAND sh -c
    "echo '*** SKIPPED: dinemo::backbone is not built (DINEMO_BUILD_BACKBONE=OFF); the backbone tests did not run ***'; exit 77")
  set_tests_properties(backbone_skipped PROPERTIES SKIP_RETURN_CODE 77)
  return()
endif()

set(_models "${PROJECT_BINARY_DIR}/models")
add_test(NAME backbone_fetch_models COMMAND sh -c
  "DINEMO_MODELS_DIR='${_models}' '${PROJECT_SOURCE_DIR}/scripts/fetch_models' || { echo '*** SKIPPED: scripts/fetch_models failed (node, npm or the npm registry unavailable); the MobileNetV2 tests will skip ***'; exit 77; }")
set_tests_properties(backbone_fetch_models PROPERTIES FIXTURES_SETUP dinemo_backbone_models
  SKIP_RETURN_CODE 77 TIMEOUT 300 LABELS backbone)

# The npm folder of tests/oracles (tests/io declares it; this room is configured first, so the
# same default and fixture name are spelled here when it is not defined yet).
if(NOT DEFINED DINEMO_NODE_ORACLES_DIR)
  set(_oracles "${PROJECT_BINARY_DIR}/oracles")
  set(_oracles_fixture dinemo_node_oracles)
else()
  set(_oracles "${DINEMO_NODE_ORACLES_DIR}")
  set(_oracles_fixture "${DINEMO_NODE_ORACLES_FIXTURE}")
endif()
if(_oracles_fixture)
  # One fixture name per discovered test: the model fixture pulls in npm's.
  set_tests_properties(backbone_fetch_models PROPERTIES FIXTURES_REQUIRED ${_oracles_fixture})
endif()
find_program(DINEMO_NODE_EXECUTABLE node)
if(NOT TARGET nlohmann_json::nlohmann_json)
  find_package(nlohmann_json 3 REQUIRED)
endif()

add_executable(test_backbone test_cnn_kernels.cpp test_gemm.cpp test_tfjs_loader.cpp test_tfjs_oracle.cpp)
target_link_libraries(test_backbone PRIVATE dinemo::backbone ${DINEMO_LINK_CORE} nlohmann_json::nlohmann_json
  dinemo_catch_main)
dinemo_strict_warnings(test_backbone)
dinemo_unity_build(test_backbone)
target_compile_definitions(test_backbone PRIVATE
  DINEMO_BACKBONE_MODEL_DEFAULT="${_models}/mobilenet_v2/model.json"
  DINEMO_NODE_DEFAULT="${DINEMO_NODE_EXECUTABLE}"
  DINEMO_TFJS_NODE_PATH_DEFAULT="${_oracles}/node_modules")
catch_discover_tests(test_backbone WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
  PROPERTIES
    ENVIRONMENT "DINEMO_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp"
    FIXTURES_REQUIRED dinemo_backbone_models
    LABELS backbone
    SKIP_REGULAR_EXPRESSION "${DINEMO_SKIP_REGEX}")

# The native ViT (DINOv2) and its checkpoint readers, against torch run at test time
# (tests/oracles/torch_*.py); without torch they skip. No model fixture: every file is made here.
find_package(PkgConfig REQUIRED)
pkg_check_modules(DINEMO_TEST_LIBZIP REQUIRED IMPORTED_TARGET libzip)
add_executable(test_vit test_checkpoint.cpp test_dinov2.cpp test_dinov2_alloc.cpp test_feature_pca.cpp)
target_link_libraries(test_vit PRIVATE dinemo::backbone ${DINEMO_LINK_CORE} PkgConfig::DINEMO_TEST_LIBZIP
  dinemo_catch_main)
# onnxruntime-node (the npm folder of tests/oracles) for the hidden [.ort] case; onnx_test_support.hpp
# also wants a models folder, which these tests do not use.
target_compile_definitions(test_vit PRIVATE
  DINEMO_NODE_DEFAULT="${DINEMO_NODE_EXECUTABLE}"
  DINEMO_ORT_NODE_PATH_DEFAULT="${_oracles}/node_modules"
  DINEMO_ONNX_MODELS_DEFAULT="")
dinemo_strict_warnings(test_vit)
dinemo_unity_build(test_vit)
# Its replacement operator new/delete must stay in a TU of its own (GCC inlines them elsewhere
# and then warns about mismatched new/delete).
set_source_files_properties(test_dinov2_alloc.cpp PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
catch_discover_tests(test_vit WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
  PROPERTIES
    ENVIRONMENT "DINEMO_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp"
    LABELS backbone
    SKIP_REGULAR_EXPRESSION "${DINEMO_SKIP_REGEX}")
add_test(NAME dinov2_onnxruntime COMMAND test_vit "[.ort]" WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(dinov2_onnxruntime PROPERTIES
  ENVIRONMENT "DINEMO_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp"
  LABELS backbone
  SKIP_REGULAR_EXPRESSION "${DINEMO_SKIP_REGEX}")
if(_oracles_fixture)
  set_tests_properties(dinov2_onnxruntime PROPERTIES FIXTURES_REQUIRED ${_oracles_fixture})
endif()
