# image → ONNX backbone → .npy features. Needs dinemo::onnx (OpenCV) and dinemo::io.
if(NOT TARGET dinemo::onnx OR NOT TARGET dinemo::io)
  return()
endif()
add_executable(example_onnx_features main.cpp)
target_link_libraries(example_onnx_features PRIVATE dinemo::onnx dinemo::io)
dinemo_strict_warnings(example_onnx_features)

# Run on the tiny DINOv2 of the tests' fixture and compare with PyTorch (tests/onnx/make_models.py).
if(DINEMO_BUILD_TESTS AND TARGET test_onnx)
  set(_models "${PROJECT_BINARY_DIR}/tests/onnx/models")
  set(_out "${CMAKE_CURRENT_BINARY_DIR}/tiny_70x84_features.npy")
  add_test(NAME example_onnx_features
    COMMAND example_onnx_features ${_models}/tiny_70x84.onnx ${_models}/tiny_70x84_image.png ${_out}
            --size 70x84 --threads 1)
  add_test(NAME example_onnx_features_vs_torch
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_features.py ${_out}
            ${_models}/tiny_70x84_torch.npy)
  set_tests_properties(example_onnx_features PROPERTIES
    FIXTURES_REQUIRED dinemo_onnx_models FIXTURES_SETUP dinemo_onnx_features_out LABELS onnx)
  set_tests_properties(example_onnx_features_vs_torch PROPERTIES
    FIXTURES_REQUIRED "dinemo_onnx_models;dinemo_onnx_features_out" LABELS onnx)
endif()
