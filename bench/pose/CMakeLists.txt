if(NOT TARGET dinemo::ceres)
  return()
endif()
dinemo_add_bench(bench_pose SOURCES bench_pose.cpp LIBS dinemo::ceres)
target_include_directories(bench_pose PRIVATE ${PROJECT_SOURCE_DIR}/tests)
# Issue 4 §7 accuracy tables (a plain executable, not a ctest; see docs/benchmarks.md).
add_executable(accuracy_table accuracy_table.cpp)
target_link_libraries(accuracy_table PRIVATE dinemo::dinemo dinemo::ceres Threads::Threads)
dinemo_strict_warnings(accuracy_table)
