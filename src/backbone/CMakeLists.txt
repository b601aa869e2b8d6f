# dinemo::backbone — native CNN backbones read from TF.js layers models (MobileNetV2 from nsfwjs,
# scripts/fetch_models). nlohmann-json is header-only and private: the public headers do not
# include it.
if(NOT TARGET nlohmann_json::nlohmann_json)
  find_package(nlohmann_json 3 REQUIRED)
endif()
find_package(PkgConfig REQUIRED)
# The name must match cmake/dinemoConfig.cmake.in (the export refers to it).
pkg_check_modules(DINEMO_LIBCRYPTO REQUIRED IMPORTED_TARGET libcrypto)
# libzip reads torch.save checkpoints. It is linked by its absolute path (no imported target), so
# the exported backbone target needs nothing more from dinemoConfig than it did.
pkg_check_modules(DINEMO_BACKBONE_LIBZIP REQUIRED libzip)
# The archive holds two parts: the readers of untrusted bytes (checkpoints, model files), which
# get every sanitizer check the build can give (cmake/DinemoSanitize.cmake) as a whole, and the
# forward passes, an object library that computes on what was read. Each part is one unity TU
# (cmake/DinemoUnity.cmake); CMake leaves a source with options of its own out of them.
add_library(dinemo_backbone STATIC
  checkpoint.cpp
  checkpoint_safetensors.cpp
  checkpoint_torch.cpp
  cnn_graph.cpp
  sha256.cpp
  tfjs_model.cpp)
add_library(dinemo::backbone ALIAS dinemo_backbone)
set_target_properties(dinemo_backbone PROPERTIES EXPORT_NAME backbone POSITION_INDEPENDENT_CODE ON)
target_link_libraries(dinemo_backbone
  PUBLIC dinemo::dinemo
  PRIVATE $<BUILD_INTERFACE:nlohmann_json::nlohmann_json> $<LINK_ONLY:PkgConfig::DINEMO_LIBCRYPTO>
          ${DINEMO_BACKBONE_LIBZIP_LINK_LIBRARIES})
target_include_directories(dinemo_backbone SYSTEM PRIVATE $<BUILD_INTERFACE:${DINEMO_BACKBONE_LIBZIP_INCLUDE_DIRS}>)
dinemo_strict_warnings(dinemo_backbone)
dinemo_sanitize_reader(dinemo_backbone)
dinemo_unity_build(dinemo_backbone)

add_library(dinemo_backbone_forward OBJECT
  cnn_kernels.cpp
  parallel.cpp
  tfjs_cnn_extractor.cpp
  dinov2.cpp
  feature_pca.cpp)
set_target_properties(dinemo_backbone_forward PROPERTIES POSITION_INDEPENDENT_CODE ON)
target_link_libraries(dinemo_backbone_forward PRIVATE dinemo::dinemo $<BUILD_INTERFACE:nlohmann_json::nlohmann_json>)
dinemo_strict_warnings(dinemo_backbone_forward)
dinemo_unity_build(dinemo_backbone_forward)
# dinov2.cpp's model holds types of its anonymous namespace, which GCC reports once the file is
# included by the unity TU rather than compiled as the main file; it is still one TU.
target_compile_options(dinemo_backbone_forward PRIVATE $<$<CXX_COMPILER_ID:GNU>:-Wno-subobject-linkage>)
# On x86-64 the AVX-512 GEMM and row kernels (gemm_avx512.hpp: DINEMO_AVX512_FN functions, not
# whole units built for AVX-512); parallel.cpp calls them only where the CPU has it.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "^(x86_64|AMD64|amd64)$")
  target_sources(dinemo_backbone_forward PRIVATE gemm_avx512.cpp vit_kernels_avx512.cpp)
  # GCC 12's AVX-512 intrinsics start from deliberately undefined vectors (_mm512_undefined_ps),
  # which -W(maybe-)uninitialized reports once they are inlined (GCC bug 105593, fixed in 13).
  set_source_files_properties(gemm_avx512.cpp vit_kernels_avx512.cpp PROPERTIES COMPILE_OPTIONS
    "$<$<CXX_COMPILER_ID:GNU>:-Wno-maybe-uninitialized;-Wno-uninitialized>")
  target_compile_definitions(dinemo_backbone_forward PRIVATE DINEMO_BACKBONE_AVX512_GEMM=1)
endif()
target_sources(dinemo_backbone PRIVATE $<TARGET_OBJECTS:dinemo_backbone_forward>)
