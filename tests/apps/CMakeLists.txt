# End-to-end tests of the dinemo CLI: real runs on generated data, and the error contract
# (non-zero exit, one clear line, nothing half-written).
if(TARGET dinemo_cli)
  find_program(DINEMO_BASH bash REQUIRED)
  add_test(NAME cli_end_to_end
    COMMAND ${DINEMO_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/cli_end_to_end.sh $<TARGET_FILE:dinemo_cli>
            ${CMAKE_CURRENT_BINARY_DIR}/cli_work ${DINEMO_DATA_DIR})
  set_tests_properties(cli_end_to_end PROPERTIES TIMEOUT 600 SKIP_REGULAR_EXPRESSION "${DINEMO_SKIP_REGEX}")
  # train --resume after SIGINT and SIGKILL at random points gives the uninterrupted run's files.
  add_test(NAME cli_resume
    COMMAND ${DINEMO_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/cli_resume.sh $<TARGET_FILE:dinemo_cli>
            ${CMAKE_CURRENT_BINARY_DIR}/cli_resume_work)
  set_tests_properties(cli_resume PROPERTIES TIMEOUT 300)
  # --backbone mobilenetv2 end to end, on the model the backbone tests' fixture fetches.
  add_test(NAME cli_backbone
    COMMAND ${DINEMO_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/cli_backbone.sh $<TARGET_FILE:dinemo_cli>
            ${CMAKE_CURRENT_BINARY_DIR}/cli_backbone_work ${PROJECT_BINARY_DIR}/models
            ${PROJECT_BINARY_DIR}/tests/onnx/models)
  set_tests_properties(cli_backbone PROPERTIES TIMEOUT 600 SKIP_REGULAR_EXPRESSION "${DINEMO_SKIP_REGEX}")
  # --backbone dinov2: on a seeded checkpoint torch writes at test time (skips without torch).
  if(TARGET dinemo::backbone)
    add_test(NAME cli_dinov2
      COMMAND ${DINEMO_BASH} ${CMAKE_CURRENT_SOURCE_DIR}/cli_dinov2.sh $<TARGET_FILE:dinemo_cli>
              ${CMAKE_CURRENT_BINARY_DIR}/cli_dinov2_work ${PROJECT_SOURCE_DIR})
    set_tests_properties(cli_dinov2 PROPERTIES TIMEOUT 600 SKIP_REGULAR_EXPRESSION "${DINEMO_SKIP_REGEX}")
  endif()
  set(_fixtures "")
  if(TARGET dinemo::backbone)
    list(APPEND _fixtures dinemo_backbone_models)
  endif()
  if(TARGET dinemo::onnx)
    list(APPEND _fixtures dinemo_onnx_models)
  endif()
  if(_fixtures)
    set_tests_properties(cli_backbone PROPERTIES FIXTURES_REQUIRED "${_fixtures}")
  endif()
endif()

# The CLI's own helpers (apps/dinemo/*.hpp), unit-tested without running a command.
if(TARGET dinemo_cli)
  dinemo_add_test(test_cli_helpers SOURCES test_progress.cpp LIBS dinemo::io)
  target_include_directories(test_cli_helpers PRIVATE ${PROJECT_SOURCE_DIR}/apps/dinemo)
endif()
