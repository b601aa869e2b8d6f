# Reference renderer through Mesa llvmpipe (OSMesa, GL 3.3 core): face ids into an R32UI target
# with depth test LESS. Used by the conformance test and by bench/render. Skipped without OSMesa.
find_package(PkgConfig QUIET)
if(PkgConfig_FOUND)
  pkg_check_modules(OSMESA QUIET IMPORTED_TARGET osmesa)
endif()
if(NOT OSMESA_FOUND)
  message(STATUS "dinemo: OSMesa not found (libosmesa6-dev); the llvmpipe conformance test and benchmark are not built")
  return()
endif()
add_library(dinemo_mesa_ref STATIC mesa_rasterizer.cpp)
target_include_directories(dinemo_mesa_ref PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(dinemo_mesa_ref PUBLIC dinemo::dinemo PRIVATE PkgConfig::OSMESA)
dinemo_strict_warnings(dinemo_mesa_ref)
