if(NOT TARGET dinemo::ceres)
  return()
endif()
dinemo_add_bench(bench_pose SOURCES bench_pose.cpp LIBS ${DINEMO_LINK_CERES} SMOKE "car_polish0_1t$|car_default_init_only")
target_include_directories(bench_pose PRIVATE ${PROJECT_SOURCE_DIR}/tests)
# A second build of the same benchmark for the deployment case (-march=native), so that the
# portable and the native figures come from one configuration. Built on request only
# (`--target bench_pose_native`): it is a second heavy Ceres TU, and scripts/test's time is tight.
dinemo_add_bench(bench_pose_native NATIVE SOURCES bench_pose.cpp LIBS dinemo::ceres)
set_target_properties(bench_pose_native PROPERTIES EXCLUDE_FROM_ALL TRUE)
target_include_directories(bench_pose_native PRIVATE ${PROJECT_SOURCE_DIR}/tests)
# Accuracy tables (a plain executable, not a ctest; see docs/benchmarks.md).
add_executable(accuracy_table accuracy_table.cpp)
target_link_libraries(accuracy_table PRIVATE ${DINEMO_LINK_CERES} ${DINEMO_LINK_CORE} Threads::Threads)
dinemo_strict_warnings(accuracy_table)
