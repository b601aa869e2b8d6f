# A downstream project that uses dinemo::dinemo alone, either installed or as a subdirectory.
cmake_minimum_required(VERSION 3.24)
project(dinemo_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

if(DINEMO_SOURCE_DIR)
  # EXCLUDE_FROM_ALL: build only what the consumer links (dinemo::dinemo is header-only).
  add_subdirectory(${DINEMO_SOURCE_DIR} dinemo EXCLUDE_FROM_ALL)
else()
  find_package(dinemo 0.1 REQUIRED)
endif()

# The core package must not drag in the heavy dependencies.
foreach(t Ceres::ceres ceres opencv_core opencv_dnn TinyGLTF::TinyGLTF)
  if(TARGET ${t})
    message(FATAL_ERROR "dinemo::dinemo leaked dependency target ${t} into the consumer")
  endif()
endforeach()
get_target_property(_deps dinemo::dinemo INTERFACE_LINK_LIBRARIES)
message(STATUS "dinemo::dinemo links: ${_deps}")
foreach(d IN LISTS _deps)
  # The serial OpenBLAS of core/gemm.hpp is linked by path (DINEMO_USE_OPENBLAS).
  if(NOT d MATCHES "^(Eigen3::Eigen|Threads::Threads)$" AND NOT d MATCHES "openblas")
    message(FATAL_ERROR "dinemo::dinemo links ${d}; only Eigen, Threads and OpenBLAS are allowed")
  endif()
endforeach()

add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE dinemo::dinemo)

# One PoseEstimator::Estimate call: header-only through add_subdirectory (dinemo::ceres), against
# the compiled estimator when installed (dinemo::ceres_static), so that both modes are built and
# run. Requested after the checks above, which are about the core target alone.
if(DINEMO_SOURCE_DIR)
  if(TARGET dinemo::ceres)
    add_executable(consumer_pose pose_main.cpp)
    target_link_libraries(consumer_pose PRIVATE dinemo::ceres)
  endif()
else()
  find_package(dinemo 0.1 COMPONENTS ceres_static)
  if(TARGET dinemo::ceres_static)
    add_executable(consumer_pose pose_main.cpp)
    target_link_libraries(consumer_pose PRIVATE dinemo::ceres_static)
  endif()
endif()
if(NOT TARGET consumer_pose)
  message(STATUS "consumer: no Ceres component, consumer_pose is not built")
endif()
