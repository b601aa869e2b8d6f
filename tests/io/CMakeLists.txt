# dinemo::io tests. Oracles: numpy/scipy scripts (tests/oracles/*.py, run with /usr/bin/python3),
# the Khronos glTF validator (node, tests/oracles/validate_gltf.js) and the shared reference data.

# --- node oracles (shared with tests/onnx): npm ci into the build tree, once per lock file ----
set(DINEMO_NODE_ORACLES_DIR "${PROJECT_BINARY_DIR}/oracles" CACHE PATH
    "Folder where tests/oracles/package.json is installed (its node_modules serve the node oracles)")
set(DINEMO_NODE_ORACLES_FIXTURE dinemo_node_oracles CACHE INTERNAL "CTest fixture that runs npm ci")
add_test(NAME node_oracles_npm_ci
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR}/tests/oracles -DDEST=${DINEMO_NODE_ORACLES_DIR}
          -P ${PROJECT_SOURCE_DIR}/tests/oracles/npm_setup.cmake)
set_tests_properties(node_oracles_npm_ci PROPERTIES FIXTURES_SETUP dinemo_node_oracles TIMEOUT 600
  RESOURCE_LOCK dinemo_node_oracles_dir)

if(NOT TARGET dinemo::io)
  add_test(NAME io_skipped COMMAND sh -c "echo '*** SKIPPED: dinemo::io is not built ***'; exit 77")
  set_tests_properties(io_skipped PROPERTIES SKIP_RETURN_CODE 77)
  return()
endif()

find_program(DINEMO_NODE_EXECUTABLE node)
set(_io_defs
  DINEMO_ORACLES_DIR="${PROJECT_SOURCE_DIR}/tests/oracles"
  DINEMO_NODE_DEFAULT="${DINEMO_NODE_EXECUTABLE}"
  DINEMO_NODE_MODULES_DEFAULT="${DINEMO_NODE_ORACLES_DIR}/node_modules")

dinemo_add_test(test_io
  SOURCES test_atomic_file.cpp test_off_obj.cpp test_gltf.cpp test_npy.cpp test_image_io.cpp
          test_annotation_io.cpp test_pascal3d_projection.cpp test_robustness.cpp
          test_dataset_writer.cpp test_record_input.cpp test_checkpoint_io.cpp test_textured_mesh.cpp
          test_predictions_io.cpp test_limits.cpp
  LIBS dinemo::io)
target_compile_definitions(test_io PRIVATE ${_io_defs})

# The validator tests need the npm fixture, so they live in their own executable.
add_executable(test_io_node test_neural_mesh_io.cpp)
target_link_libraries(test_io_node PRIVATE ${DINEMO_LINK_CORE} dinemo::io dinemo_catch_main)
target_compile_definitions(test_io_node PRIVATE ${_io_defs})
dinemo_strict_warnings(test_io_node)
catch_discover_tests(test_io_node WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
  PROPERTIES ENVIRONMENT "DINEMO_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp"
             FIXTURES_REQUIRED dinemo_node_oracles
             SKIP_REGULAR_EXPRESSION "${DINEMO_SKIP_REGEX}")

# An installed-package consumer of dinemo::io (find_package(dinemo COMPONENTS io)).
add_test(NAME io_consumer_installed_package
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBUILD_DIR=${PROJECT_BINARY_DIR}
          -DWORK_DIR=${CMAKE_CURRENT_BINARY_DIR}/consumer
          "-DCONSUMER_CXX_FLAGS=${CMAKE_CXX_FLAGS}" "-DCONSUMER_LINK_FLAGS=${CMAKE_EXE_LINKER_FLAGS}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run_io_consumer.cmake)
set_tests_properties(io_consumer_installed_package PROPERTIES TIMEOUT 600)
