# Builds tests/consumer twice from ctest: against the installed package, and via add_subdirectory.
# The consumer is a separate project built with its own default flags, so a sanitizer build would
# only repeat the Release build's check (and could not link its instrumented libraries): there
# the check is left out.
if(CMAKE_CXX_FLAGS MATCHES "-fsanitize=")
  message(STATUS "dinemo: consumer checks run in the unsanitized build only")
  return()
endif()
set(_work "${CMAKE_CURRENT_BINARY_DIR}")
add_test(NAME consumer_installed_package
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBUILD_DIR=${PROJECT_BINARY_DIR}
          -DWORK_DIR=${_work}/installed -DMODE=installed -P ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.cmake)
add_test(NAME consumer_add_subdirectory
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR} -DBUILD_DIR=${PROJECT_BINARY_DIR}
          -DWORK_DIR=${_work}/subdir -DMODE=subdirectory -P ${CMAKE_CURRENT_SOURCE_DIR}/run_consumer.cmake)
set_tests_properties(consumer_installed_package consumer_add_subdirectory PROPERTIES TIMEOUT 600
  SKIP_REGULAR_EXPRESSION "${DINEMO_SKIP_REGEX}")
