# dinemo test suite: Catch2 v2 executables (one per room), discovered into ctest.
find_package(Catch2 2 REQUIRED)
include(Catch)

# A test that cannot run (reference data, an oracle or a tool absent) prints "*** SKIPPED: why"
# and returns; ctest reports it as skipped, never as passed. Catch2 v2 has no skip of its own.
set(DINEMO_SKIP_REGEX "[*][*][*] SKIPPED")

# Sources shared by every test executable (Catch2's main is compiled once).
add_library(dinemo_catch_main STATIC catch_main.cpp)
# Catch2's own implementation: neither its speed nor its instrumentation is under test, and it is
# the largest single TU of the suite.
set_source_files_properties(catch_main.cpp PROPERTIES COMPILE_OPTIONS "-O1;-fno-sanitize=all")
target_link_libraries(dinemo_catch_main PUBLIC Catch2::Catch2)
target_compile_definitions(dinemo_catch_main PUBLIC
  DINEMO_DATA_DIR="${DINEMO_DATA_DIR}"
  DINEMO_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
target_include_directories(dinemo_catch_main PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})

# dinemo_add_test(name SOURCES a.cpp ... LIBS dinemo::io ...)
function(dinemo_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ${T_LIBS} ${DINEMO_LINK_CORE} dinemo_catch_main)
  dinemo_strict_warnings(${name})
  dinemo_unity_build(${name})
  catch_discover_tests(${name} WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
    PROPERTIES ENVIRONMENT "DINEMO_TEST_TMP=${CMAKE_CURRENT_BINARY_DIR}/tmp"
               SKIP_REGULAR_EXPRESSION "${DINEMO_SKIP_REGEX}")
endfunction()

if(DINEMO_HAVE_CERES)
  set(DINEMO_TEST_CERES_LIBS ${DINEMO_LINK_CERES})
  set(DINEMO_TEST_CERES_DEFS DINEMO_TEST_WITH_CERES=1)
endif()

# Every folder here with a CMakeLists.txt is a test room (core, io, render, ...), except
# tests/consumer, which is a separate project built by consumer_check.
file(GLOB _rooms CONFIGURE_DEPENDS LIST_DIRECTORIES true "${CMAKE_CURRENT_SOURCE_DIR}/*")
foreach(d IN LISTS _rooms)
  get_filename_component(_name "${d}" NAME)
  if(_name STREQUAL "headers" AND NOT DINEMO_BUILD_HEADER_CHECK)
    continue()
  endif()
  if(IS_DIRECTORY "${d}" AND EXISTS "${d}/CMakeLists.txt" AND NOT _name STREQUAL "consumer")
    add_subdirectory("${d}")
  endif()
endforeach()
