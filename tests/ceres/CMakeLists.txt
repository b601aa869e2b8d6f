if(NOT TARGET dinemo::ceres)
  message(STATUS "dinemo: tests/ceres skipped (no Ceres)")
  return()
endif()
dinemo_add_test(test_ceres
  SOURCES test_ceres.cpp
  LIBS dinemo::ceres)
