# image + DINOv2 checkpoint run natively + neural mesh → pose. Needs dinemo::backbone, dinemo::io,
# dinemo::ceres.
if(NOT TARGET dinemo::backbone OR NOT TARGET dinemo::io OR NOT TARGET dinemo::ceres)
  return()
endif()
add_executable(example_dinov2_pose main.cpp)
target_link_libraries(example_dinov2_pose PRIVATE dinemo::backbone dinemo::io ${DINEMO_LINK_CERES})
dinemo_strict_warnings(example_dinov2_pose)

# End to end on a seeded checkpoint torch writes at test time (D = 128, 2 heads), a 512² test image
# and the demo car mesh of examples/onnx_pose: checks that it runs, not accuracy (random weights).
if(DINEMO_BUILD_TESTS AND TARGET dinemo::onnx)  # examples/onnx_pose builds the demo mesh tool then
  set(_dir "${CMAKE_CURRENT_BINARY_DIR}")
  add_test(NAME example_dinov2_pose
    COMMAND sh -c "if ! /usr/bin/python3 -c 'import torch' 2>/dev/null; then echo '*** SKIPPED: no torch for the seeded checkpoint ***'; exit 0; fi
      /usr/bin/python3 \"$0\" \"$1/ck\" --embed-dim 128 --depth 2 --heads 2 --no-outputs &&
      \"$2\" \"$1/demo_car_d128.glb\" 128 > /dev/null &&
      \"$3\" \"$1/ck/model.pth\" \"$4\" \"$1/demo_car_d128.glb\" --focal 1200 > \"$1/pose.json\" &&
      /usr/bin/python3 -c 'import json, sys; p = json.load(open(sys.argv[1])); assert p[\"features\"] == [36, 36, 128], p; assert p[\"backbone\"].startswith(\"dinov2:model@\"), p; print(p)' \"$1/pose.json\""
      ${PROJECT_SOURCE_DIR}/tests/oracles/torch_dinov2.py ${_dir} $<TARGET_FILE:example_onnx_pose_demo_mesh>
      $<TARGET_FILE:example_dinov2_pose> ${PROJECT_SOURCE_DIR}/tests/data/gltf/Duck/glTF/DuckCM.png)
  set_tests_properties(example_dinov2_pose PROPERTIES SKIP_REGULAR_EXPRESSION "[*][*][*] SKIPPED" LABELS backbone)
endif()
