if(NOT TARGET dinemo::ceres)
  message(STATUS "dinemo: tests/ceres skipped (no Ceres)")
  return()
endif()
dinemo_add_test(test_ceres
  SOURCES test_ceres.cpp
  LIBS ${DINEMO_LINK_CERES})
if(CMAKE_CXX_FLAGS MATCHES "sanitize=address")
  target_compile_definitions(test_ceres PRIVATE DINEMO_SANITIZED_WITH_PREBUILT_CERES=1)
endif()

# A fixed feature dimension (PoseEstimator<float, 128>) instantiated in the test itself: its own
# executable, so that this second estimator compiles beside test_ceres. It checks a compile-time
# configuration against the dynamic one on the same code, which the sanitizer build already runs
# through test_ceres, so it is built where no sanitizer is.
if(NOT CMAKE_CXX_FLAGS MATCHES "-fsanitize=")
  dinemo_add_test(test_ceres_fixed_dim
    SOURCES test_fixed_dim.cpp
    LIBS ${DINEMO_LINK_CERES})
endif()
