# image + ONNX backbone + neural mesh → pose + overlay. Needs dinemo::onnx, dinemo::io, dinemo::ceres.
if(NOT TARGET dinemo::onnx OR NOT TARGET dinemo::io OR NOT TARGET dinemo::ceres)
  return()
endif()
add_executable(example_onnx_pose main.cpp)
target_link_libraries(example_onnx_pose PRIVATE dinemo::onnx dinemo::io ${DINEMO_LINK_CERES})
dinemo_strict_warnings(example_onnx_pose)
add_executable(example_onnx_pose_demo_mesh make_demo_mesh.cpp)
target_link_libraries(example_onnx_pose_demo_mesh PRIVATE dinemo::io)
dinemo_strict_warnings(example_onnx_pose_demo_mesh)

# End to end on the tests' tiny DINOv2 (D = 64) with a demo mesh and the segmenter-free PNG path:
# checks that it runs and draws, not accuracy (random weights; PoseEstimator's tests cover that).
if(DINEMO_BUILD_TESTS AND TARGET test_onnx)
  set(_models "${PROJECT_BINARY_DIR}/tests/onnx/models")
  set(_dir "${CMAKE_CURRENT_BINARY_DIR}")
  add_test(NAME example_onnx_pose_mesh COMMAND example_onnx_pose_demo_mesh ${_dir}/demo_car_d64.glb 64)
  add_test(NAME example_onnx_pose
    COMMAND sh -c "\"$0\" \"$1\" \"$2\" \"$3\" \"$4\" --size 70x84 --focal 300 --mask \"$2\" --threads 1 > \"$5\""
            $<TARGET_FILE:example_onnx_pose> ${_models}/tiny_70x84.onnx ${_models}/tiny_70x84_image.png
            ${_dir}/demo_car_d64.glb ${_dir}/overlay.png ${_dir}/pose.json)
  add_test(NAME example_onnx_pose_outputs
    COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_pose.py ${_dir}/pose.json ${_dir}/overlay.png
            ${_models}/tiny_70x84_image.png)
  set_tests_properties(example_onnx_pose_mesh PROPERTIES FIXTURES_SETUP dinemo_onnx_pose_mesh LABELS onnx)
  set_tests_properties(example_onnx_pose PROPERTIES
    FIXTURES_REQUIRED "dinemo_onnx_models;dinemo_onnx_pose_mesh" FIXTURES_SETUP dinemo_onnx_pose_out
    LABELS onnx)
  set_tests_properties(example_onnx_pose_outputs PROPERTIES
    FIXTURES_REQUIRED "dinemo_onnx_models;dinemo_onnx_pose_out" LABELS onnx)
endif()
