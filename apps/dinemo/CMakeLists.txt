# The dinemo command-line tool. Each subcommand lives in its own cmd_<name>.cpp and registers
# itself with command.hpp's registry, so adding a command touches no other file.
find_package(CLI11 REQUIRED)
file(GLOB _cmd_sources CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.cpp")
add_executable(dinemo_cli main.cpp ${_cmd_sources})
set_target_properties(dinemo_cli PROPERTIES OUTPUT_NAME dinemo)
target_link_libraries(dinemo_cli PRIVATE ${DINEMO_LINK_CERES} ${DINEMO_LINK_CORE} dinemo::io CLI11::CLI11)
target_include_directories(dinemo_cli PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
dinemo_strict_warnings(dinemo_cli)
dinemo_unity_build(dinemo_cli)
if(DINEMO_INSTALL)
  install(TARGETS dinemo_cli RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()
