# dinemo::io — file formats. Third-party parsers (tinygltf, stb, tinyobjloader) are compiled into
# this library from their headers (own *_IMPLEMENTATION units), so the installed package needs
# only the real shared libraries, libzip, matio and libcrypto (OpenSSL), which dinemoConfig re-finds.
find_package(PkgConfig REQUIRED)
if(NOT TARGET nlohmann_json::nlohmann_json)
  find_package(nlohmann_json 3 REQUIRED)
endif()
if(NOT TARGET glm::glm)
  find_package(glm REQUIRED)
endif()
pkg_check_modules(DINEMO_STB REQUIRED IMPORTED_TARGET stb)
# These names must match cmake/dinemoConfig.cmake.in (the export refers to them).
pkg_check_modules(DINEMO_LIBZIP REQUIRED IMPORTED_TARGET libzip)
pkg_check_modules(DINEMO_MATIO REQUIRED IMPORTED_TARGET matio)
pkg_check_modules(DINEMO_ZLIB REQUIRED IMPORTED_TARGET zlib)
pkg_check_modules(DINEMO_LIBCRYPTO REQUIRED IMPORTED_TARGET libcrypto)
find_path(DINEMO_TINYGLTF_INCLUDE_DIR tiny_gltf.h REQUIRED)
find_path(DINEMO_TINYOBJ_INCLUDE_DIR tiny_obj_loader.h REQUIRED)

add_library(dinemo_io STATIC
  atomic_file.cpp
  off_io.cpp
  obj_io.cpp
  gltf_io.cpp
  neural_mesh_io.cpp
  npy.cpp
  npz.cpp
  image_io.cpp
  annotation_io.cpp
  mat5_check.cpp
  dataset_io.cpp
  dataset_writer.cpp
  record_input.cpp
  checkpoint_io.cpp
  file_digest.cpp
  limits.cpp
  predictions_io.cpp
  third_party_gltf_stb.cpp
  third_party_tinyobj.cpp)
add_library(dinemo::io ALIAS dinemo_io)
set_target_properties(dinemo_io PROPERTIES EXPORT_NAME io POSITION_INDEPENDENT_CODE ON)
target_link_libraries(dinemo_io
  PUBLIC dinemo::dinemo
  PRIVATE
    $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>
    $<BUILD_INTERFACE:glm::glm>
    $<BUILD_INTERFACE:PkgConfig::DINEMO_STB>
    $<LINK_ONLY:PkgConfig::DINEMO_LIBZIP>
    $<LINK_ONLY:PkgConfig::DINEMO_MATIO>
    $<LINK_ONLY:PkgConfig::DINEMO_ZLIB>
    $<LINK_ONLY:PkgConfig::DINEMO_LIBCRYPTO>)
target_include_directories(dinemo_io SYSTEM PRIVATE
  $<BUILD_INTERFACE:${DINEMO_TINYGLTF_INCLUDE_DIR}> $<BUILD_INTERFACE:${DINEMO_TINYOBJ_INCLUDE_DIR}>)
target_include_directories(dinemo_io PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
dinemo_strict_warnings(dinemo_io)
# The implementation units are third-party code: their warnings are not ours to fix. That option
# also keeps them out of the unity TUs, as their *_IMPLEMENTATION defines need (CMake leaves a
# source with options of its own out).
set_property(SOURCE third_party_gltf_stb.cpp third_party_tinyobj.cpp APPEND PROPERTY COMPILE_OPTIONS -w)
# Files are untrusted bytes: every unit gets every sanitizer check the build can give
# (cmake/DinemoSanitize.cmake), but the image encoder, which reads nothing from a file: it is an
# object library of its own, whose objects the archive holds.
add_library(dinemo_io_png_writer OBJECT third_party_stb_write.cpp)
set_target_properties(dinemo_io_png_writer PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(dinemo_io_png_writer PRIVATE PkgConfig::DINEMO_STB)
target_compile_options(dinemo_io_png_writer PRIVATE -w)
target_sources(dinemo_io PRIVATE $<TARGET_OBJECTS:dinemo_io_png_writer>)
dinemo_sanitize_reader(dinemo_io)
# Three unity TUs (cmake/DinemoUnity.cmake): the JSON formats, which share nlohmann::json's
# instantiations, in two (the three that include core/neural_mesh.hpp apart, so that an edit of
# it rebuilds only them), and the rest; the third-party units stay apart.
dinemo_unity_build(dinemo_io)
if(DINEMO_UNITY_BUILD)
  set_target_properties(dinemo_io PROPERTIES UNITY_BUILD_MODE GROUP)
  set_source_files_properties(neural_mesh_io.cpp dataset_io.cpp checkpoint_io.cpp PROPERTIES UNITY_GROUP json_mesh)
  set_source_files_properties(gltf_io.cpp predictions_io.cpp annotation_io.cpp PROPERTIES UNITY_GROUP json)
  set_source_files_properties(atomic_file.cpp off_io.cpp obj_io.cpp npy.cpp npz.cpp image_io.cpp mat5_check.cpp
                              dataset_writer.cpp record_input.cpp file_digest.cpp limits.cpp
                              PROPERTIES UNITY_GROUP files)
endif()
