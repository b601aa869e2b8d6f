cmake_minimum_required(VERSION 3.24)
project(dinemo VERSION 0.1.0 LANGUAGES C CXX
        DESCRIPTION "Neural mesh models for category-level 3D pose estimation without 3D labels")

# ---------------------------------------------------------------------------------------------
# Options. Defaults build everything only when dinemo is the top-level project, so a consumer's
# add_subdirectory() gets the library targets and nothing else.
# ---------------------------------------------------------------------------------------------
option(DINEMO_BUILD_TESTS "Build the test suite" ${PROJECT_IS_TOP_LEVEL})
option(DINEMO_BUILD_APPS "Build the dinemo command-line tool" ${PROJECT_IS_TOP_LEVEL})
option(DINEMO_BUILD_BENCH "Build the Google Benchmark suite" ${PROJECT_IS_TOP_LEVEL})
option(DINEMO_BUILD_EXAMPLES "Build the examples" ${PROJECT_IS_TOP_LEVEL})
option(DINEMO_BUILD_IO "Build dinemo::io (tinygltf, stb, tinyobjloader, libzip, matio)" ON)
option(DINEMO_BUILD_CERES "Build dinemo::ceres when Ceres is found" ON)
option(DINEMO_BUILD_ONNX "Build dinemo::onnx when OpenCV's dnn module is found" ON)
option(DINEMO_INSTALL "Generate the install rules" ${PROJECT_IS_TOP_LEVEL})
option(DINEMO_BUILD_STATIC
       "Build dinemo::dinemo_static and dinemo::ceres_static (the common configurations compiled once); the CLI, tests and benchmarks link them"
       ON)
option(DINEMO_BUILD_HEADER_CHECK "Compile every public header alone (part of the tests)" ON)
option(DINEMO_USE_OPENBLAS
       "Large float GEMMs through a single-threaded OpenBLAS (kernels picked for the CPU at run time)" ON)
option(DINEMO_BUILD_FUZZERS
       "Build the libFuzzer targets of tests/fuzz (Clang only; dinemo::io and dinemo::backbone get ASan, UBSan and coverage)"
       OFF)
set(DINEMO_DATA_DIR "${PROJECT_SOURCE_DIR}/tests/data" CACHE PATH
    "Real reference data (pascal3d-sample, nemo-cuboids, gltf; shipped in tests/data)")

if(PROJECT_IS_TOP_LEVEL)
  set(CMAKE_CXX_STANDARD 20)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  set(CMAKE_CXX_EXTENSIONS OFF)
  if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
    set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
  endif()
endif()

# The fuzz build instruments everything it compiles; tests/fuzz/README.md gives the configuration.
if(DINEMO_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "DINEMO_BUILD_FUZZERS needs Clang (libFuzzer); configure with CXX=clang++ CC=clang")
  endif()
  string(APPEND CMAKE_CXX_FLAGS " -fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=undefined -fno-omit-frame-pointer")
  string(APPEND CMAKE_C_FLAGS " -fsanitize=address,undefined,fuzzer-no-link -fno-omit-frame-pointer")
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)
list(APPEND CMAKE_MODULE_PATH "${PROJECT_SOURCE_DIR}/cmake")
include(DinemoWarnings)
include(DinemoUnity)
include(DinemoSanitize)

# ---------------------------------------------------------------------------------------------
# dinemo::dinemo — header-only core (core/, render/, likelihood/, synth/, train/, ...): Eigen only.
# ---------------------------------------------------------------------------------------------
if(NOT TARGET Eigen3::Eigen)
  find_package(Eigen3 3.4 REQUIRED NO_MODULE)
endif()
find_package(Threads REQUIRED)

add_library(dinemo INTERFACE)
add_library(dinemo::dinemo ALIAS dinemo)
target_include_directories(dinemo INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(dinemo INTERFACE cxx_std_20)
target_link_libraries(dinemo INTERFACE Eigen3::Eigen Threads::Threads)
# core/gemm.hpp: the serial OpenBLAS, so that dinemo's threads are the only ones. Debian installs
# it beside the pthread and OpenMP builds, in a directory of its own.
if(DINEMO_USE_OPENBLAS)
  find_path(DINEMO_OPENBLAS_INCLUDE_DIR cblas.h
    PATHS /usr/include/${CMAKE_LIBRARY_ARCHITECTURE}/openblas-serial NO_DEFAULT_PATH
    DOC "Directory of a single-threaded OpenBLAS's cblas.h")
  find_library(DINEMO_OPENBLAS_LIBRARY openblas
    PATHS /usr/lib/${CMAKE_LIBRARY_ARCHITECTURE}/openblas-serial NO_DEFAULT_PATH
    DOC "A single-threaded OpenBLAS library")
  if(NOT DINEMO_OPENBLAS_INCLUDE_DIR OR NOT DINEMO_OPENBLAS_LIBRARY)
    message(FATAL_ERROR "DINEMO_USE_OPENBLAS is ON but no single-threaded OpenBLAS was found "
      "(DINEMO_OPENBLAS_INCLUDE_DIR='${DINEMO_OPENBLAS_INCLUDE_DIR}', "
      "DINEMO_OPENBLAS_LIBRARY='${DINEMO_OPENBLAS_LIBRARY}'). On Debian: apt-get install "
      "libopenblas-serial-dev; elsewhere set both variables, or pass -DDINEMO_USE_OPENBLAS=OFF "
      "for Eigen's GEMM.")
  endif()
  target_include_directories(dinemo SYSTEM INTERFACE ${DINEMO_OPENBLAS_INCLUDE_DIR})
  target_link_libraries(dinemo INTERFACE ${DINEMO_OPENBLAS_LIBRARY})
  target_compile_definitions(dinemo INTERFACE DINEMO_WITH_CBLAS=1)
  message(STATUS "dinemo: GEMMs through OpenBLAS ${DINEMO_OPENBLAS_LIBRARY}")
else()
  message(STATUS "dinemo: GEMMs through Eigen (DINEMO_USE_OPENBLAS=OFF)")
endif()
set(DINEMO_EXPORTED_COMPONENTS core)

# ---------------------------------------------------------------------------------------------
# dinemo::ceres — cost functions, manifolds, refinement: adds Ceres.
# ---------------------------------------------------------------------------------------------
set(DINEMO_HAVE_CERES OFF)
if(DINEMO_BUILD_CERES)
  find_package(Ceres 2.1 QUIET)
  if(Ceres_FOUND)
    set(DINEMO_HAVE_CERES ON)
    add_library(dinemo_ceres INTERFACE)
    add_library(dinemo::ceres ALIAS dinemo_ceres)
    set_target_properties(dinemo_ceres PROPERTIES EXPORT_NAME ceres)
    target_link_libraries(dinemo_ceres INTERFACE dinemo Ceres::ceres)
    list(APPEND DINEMO_EXPORTED_COMPONENTS ceres)
  else()
    message(STATUS "dinemo: Ceres not found, dinemo::ceres is not built")
  endif()
endif()

# ---------------------------------------------------------------------------------------------
# dinemo::io — file formats; compiled implementation units live in src/io/.
# ---------------------------------------------------------------------------------------------
set(DINEMO_HAVE_IO OFF)
if(DINEMO_BUILD_IO AND EXISTS "${PROJECT_SOURCE_DIR}/src/io/CMakeLists.txt")
  add_subdirectory(src/io)
  set(DINEMO_HAVE_IO ON)
  list(APPEND DINEMO_EXPORTED_COMPONENTS io)
endif()

# ---------------------------------------------------------------------------------------------
# dinemo::onnx — OpenCV DNN adapter (optional).
# ---------------------------------------------------------------------------------------------
set(DINEMO_HAVE_ONNX OFF)
if(DINEMO_BUILD_ONNX AND EXISTS "${PROJECT_SOURCE_DIR}/src/onnx/CMakeLists.txt")
  find_package(OpenCV 4 QUIET COMPONENTS core imgproc dnn)
  if(OpenCV_FOUND)
    add_subdirectory(src/onnx)
    set(DINEMO_HAVE_ONNX ON)
    list(APPEND DINEMO_EXPORTED_COMPONENTS onnx)
  else()
    message(STATUS "dinemo: OpenCV (core, imgproc, dnn) not found, dinemo::onnx is not built")
  endif()
endif()

# ---------------------------------------------------------------------------------------------
# dinemo::backbone — native CNN backbones from TF.js layers models; compiled in src/backbone/.
# ---------------------------------------------------------------------------------------------
option(DINEMO_BUILD_BACKBONE "Build dinemo::backbone (TF.js layers CNNs run natively; nlohmann-json)" ON)
set(DINEMO_HAVE_BACKBONE OFF)
if(DINEMO_BUILD_BACKBONE AND EXISTS "${PROJECT_SOURCE_DIR}/src/backbone/CMakeLists.txt")
  add_subdirectory(src/backbone)
  set(DINEMO_HAVE_BACKBONE ON)
  list(APPEND DINEMO_EXPORTED_COMPONENTS backbone)
endif()

# ---------------------------------------------------------------------------------------------
# dinemo::dinemo_static, dinemo::ceres_static — static-library mode (include/dinemo/core/config.hpp).
# DINEMO_LINK_CORE / DINEMO_LINK_CERES: what the CLI, tests, benchmarks and examples link.
# ---------------------------------------------------------------------------------------------
set(DINEMO_LINK_CORE dinemo::dinemo)
set(DINEMO_LINK_CERES dinemo::ceres)
if(DINEMO_BUILD_STATIC)
  add_subdirectory(src/static)
  list(APPEND DINEMO_EXPORTED_COMPONENTS static)
  set(DINEMO_LINK_CORE dinemo::dinemo_static)
  if(DINEMO_HAVE_CERES)
    set(DINEMO_LINK_CERES dinemo::ceres_static)
    list(APPEND DINEMO_EXPORTED_COMPONENTS ceres_static)
  endif()
endif()

message(STATUS "dinemo ${PROJECT_VERSION}: components ${DINEMO_EXPORTED_COMPONENTS}")

if(DINEMO_BUILD_APPS AND DINEMO_HAVE_IO AND DINEMO_HAVE_CERES)
  add_subdirectory(apps/dinemo)
elseif(DINEMO_BUILD_APPS)
  message(STATUS "dinemo: the CLI needs dinemo::io and dinemo::ceres (Ceres); it is not built")
endif()
if(DINEMO_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(DINEMO_BUILD_FUZZERS AND NOT DINEMO_BUILD_TESTS)
  add_subdirectory(tests/fuzz)
endif()
option(DINEMO_BUILD_PYTHON "Build the Python package dinemo (pybind11; docs/python.md)" OFF)
if(DINEMO_BUILD_PYTHON)
  add_subdirectory(python)
endif()
if(DINEMO_BUILD_BENCH AND EXISTS "${PROJECT_SOURCE_DIR}/bench/CMakeLists.txt")
  add_subdirectory(bench)
endif()
if(DINEMO_BUILD_EXAMPLES AND EXISTS "${PROJECT_SOURCE_DIR}/examples/CMakeLists.txt")
  add_subdirectory(examples)
endif()

# ---------------------------------------------------------------------------------------------
# Install: one export set per component, so find_package(dinemo) loads only what is asked for
# (plain find_package(dinemo) gives dinemo::dinemo with Eigen and nothing else).
# ---------------------------------------------------------------------------------------------
if(DINEMO_INSTALL)
  set(DINEMO_CMAKE_DIR "${CMAKE_INSTALL_DATADIR}/cmake/dinemo")
  install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} FILES_MATCHING PATTERN "*.hpp" PATTERN "*.ipp")
  install(TARGETS dinemo EXPORT dinemo-core-targets)
  install(EXPORT dinemo-core-targets NAMESPACE dinemo:: DESTINATION ${DINEMO_CMAKE_DIR})
  if(DINEMO_HAVE_CERES)
    install(TARGETS dinemo_ceres EXPORT dinemo-ceres-targets)
    install(EXPORT dinemo-ceres-targets NAMESPACE dinemo:: DESTINATION ${DINEMO_CMAKE_DIR})
  endif()
  if(DINEMO_HAVE_IO)
    install(TARGETS dinemo_io EXPORT dinemo-io-targets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
    install(EXPORT dinemo-io-targets NAMESPACE dinemo:: DESTINATION ${DINEMO_CMAKE_DIR})
  endif()
  if(DINEMO_BUILD_STATIC)
    install(TARGETS dinemo_static EXPORT dinemo-static-targets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
    install(EXPORT dinemo-static-targets NAMESPACE dinemo:: DESTINATION ${DINEMO_CMAKE_DIR})
    if(DINEMO_HAVE_CERES)
      install(TARGETS dinemo_ceres_static EXPORT dinemo-ceres_static-targets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
      install(EXPORT dinemo-ceres_static-targets NAMESPACE dinemo:: DESTINATION ${DINEMO_CMAKE_DIR})
    endif()
  endif()
  if(DINEMO_HAVE_BACKBONE)
    install(TARGETS dinemo_backbone EXPORT dinemo-backbone-targets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
    install(EXPORT dinemo-backbone-targets NAMESPACE dinemo:: DESTINATION ${DINEMO_CMAKE_DIR})
  endif()
  if(DINEMO_HAVE_ONNX)
    install(TARGETS dinemo_onnx EXPORT dinemo-onnx-targets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
    install(EXPORT dinemo-onnx-targets NAMESPACE dinemo:: DESTINATION ${DINEMO_CMAKE_DIR})
  endif()
  configure_package_config_file(cmake/dinemoConfig.cmake.in
    "${PROJECT_BINARY_DIR}/dinemoConfig.cmake" INSTALL_DESTINATION ${DINEMO_CMAKE_DIR})
  write_basic_package_version_file("${PROJECT_BINARY_DIR}/dinemoConfigVersion.cmake"
    COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
  install(FILES "${PROJECT_BINARY_DIR}/dinemoConfig.cmake" "${PROJECT_BINARY_DIR}/dinemoConfigVersion.cmake"
    DESTINATION ${DINEMO_CMAKE_DIR})
endif()

# ---------------------------------------------------------------------------------------------
# API reference (doxygen): the `docs` target and the ctest test docs_doxygen (docs/CMakeLists.txt).
# ---------------------------------------------------------------------------------------------
option(DINEMO_BUILD_DOCS "Build the doxygen API reference (target docs, test docs_doxygen)" ${PROJECT_IS_TOP_LEVEL})
if(DINEMO_BUILD_DOCS AND DINEMO_BUILD_TESTS)
  add_subdirectory(docs)
endif()
