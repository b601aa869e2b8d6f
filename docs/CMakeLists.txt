# API reference (doxygen). `cmake --build <build> --target docs` writes <build>/docs/html; the
# ctest test docs_doxygen builds that target, and any doxygen warning (a malformed doc comment)
# fails it (Doxyfile.in: WARN_AS_ERROR = FAIL_ON_WARNINGS). Without doxygen the test reports
# SKIPPED instead.
find_package(Doxygen QUIET COMPONENTS doxygen)

if(NOT DOXYGEN_FOUND)
  add_test(NAME docs_doxygen COMMAND sh -c
    "echo '*** SKIPPED: doxygen not found (apt-get install doxygen); the API reference was not built ***'; exit 77")
  set_tests_properties(docs_doxygen PROPERTIES SKIP_RETURN_CODE 77 LABELS docs)
  return()
endif()

set(DINEMO_DOCS_OUTPUT_DIR "${CMAKE_CURRENT_BINARY_DIR}")
configure_file(Doxyfile.in "${CMAKE_CURRENT_BINARY_DIR}/Doxyfile" @ONLY)

add_custom_target(docs
  COMMAND Doxygen::doxygen "${CMAKE_CURRENT_BINARY_DIR}/Doxyfile"
  WORKING_DIRECTORY "${CMAKE_CURRENT_BINARY_DIR}"
  SOURCES Doxyfile.in method.md
  COMMENT "doxygen: API reference in ${CMAKE_CURRENT_BINARY_DIR}/html"
  VERBATIM)

add_test(NAME docs_doxygen COMMAND ${CMAKE_COMMAND} --build "${PROJECT_BINARY_DIR}" --target docs)
set_tests_properties(docs_doxygen PROPERTIES LABELS docs TIMEOUT 300)
