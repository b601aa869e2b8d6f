# The dinemo command-line tool. Each subcommand lives in its own cmd_<name>.cpp and registers
# itself with command.hpp's registry, so adding a command touches no other file.
find_package(CLI11 REQUIRED)
file(GLOB _cmd_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp")
add_executable(dinemo_cli main.cpp ${_cmd_sources})
set_target_properties(dinemo_cli PROPERTIES OUTPUT_NAME dinemo)
target_link_libraries(dinemo_cli PRIVATE ${DINEMO_LINK_CERES} ${DINEMO_LINK_CORE} dinemo::io CLI11::CLI11)
target_include_directories(dinemo_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
# --backbone onnx:... and tfjs:... / mobilenetv2 (apps/dinemo/backbone.hpp) where those targets exist.
if(DINEMO_HAVE_ONNX)
  target_link_libraries(dinemo_cli PRIVATE dinemo::onnx)
  target_compile_definitions(dinemo_cli PRIVATE DINEMO_CLI_WITH_ONNX=1)
endif()
if(DINEMO_HAVE_BACKBONE)
  target_link_libraries(dinemo_cli PRIVATE dinemo::backbone)
  target_compile_definitions(dinemo_cli PRIVATE DINEMO_CLI_WITH_BACKBONE=1)
endif()
dinemo_strict_warnings(dinemo_cli)
dinemo_unity_build(dinemo_cli)
# Two unity TUs rather than one: after an edit of a header every command includes, the two
# compile on the two cores at once instead of one TU on one core. They are balanced by hand
# (docs/benchmarks.md, "Build and test time"). Ninja starts ready units in the order of the
# build file: the libraries' first, then the group of the first source (main.cpp). So that
# group, "heavy" (main, train, which instantiates the whole training, correspond and most light
# commands), starts first, when dinemo::io's units are done, and is the longer one; "other" (the
# rest, evaluate and a new command included) starts once the static estimator is rebuilt.
if(DINEMO_UNITY_BUILD)
  set(_cli_heavy main.cpp cmd_train.cpp cmd_correspond.cpp cmd_template.cpp cmd_neural_mesh.cpp
                 cmd_overlay.cpp cmd_info.cpp cmd_project.cpp)
  set_target_properties(dinemo_cli PROPERTIES UNITY_BUILD_MODE GROUP)
  foreach(_src main.cpp ${_cmd_sources})
    get_filename_component(_name "${_src}" NAME)
    if(_name IN_LIST _cli_heavy)
      set_source_files_properties(${_src} PROPERTIES UNITY_GROUP heavy)
    else()
      set_source_files_properties(${_src} PROPERTIES UNITY_GROUP other)
    endif()
  endforeach()
endif()
if(DINEMO_INSTALL)
  install(TARGETS dinemo_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
