if(NOT TARGET dinemo::ceres)
  message(STATUS "dinemo: tests/ceres skipped (no Ceres)")
  return()
endif()
dinemo_add_test(test_ceres
  SOURCES test_ceres.cpp
  LIBS dinemo::ceres)
if(CMAKE_CXX_FLAGS MATCHES "sanitize=address")
  target_compile_definitions(test_ceres PRIVATE DINEMO_SANITIZED_WITH_PREBUILT_CERES=1)
endif()
