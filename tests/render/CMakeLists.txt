# Rasteriser room: kernel vs naive twin, interpolation and pose derivatives, shading, and (with
# OSMesa) conformance with Mesa llvmpipe.
set(_libs ${DINEMO_TEST_CERES_LIBS})
set(_defs ${DINEMO_TEST_CERES_DEFS})
if(TARGET dinemo::io)
  list(APPEND _libs dinemo::io)
  list(APPEND _defs DINEMO_TEST_WITH_IO=1)
endif()
# test_interpolate.cpp comes first: it includes Ceres (whose glog defines CHECK) before Catch, and
# in the unity TU every later file must see Catch's CHECK, not glog's.
dinemo_add_test(test_render
  SOURCES test_interpolate.cpp test_rasterizer.cpp test_shading.cpp test_textured_shading.cpp
  LIBS ${_libs})
target_compile_definitions(test_render PRIVATE ${_defs})

add_subdirectory(mesa)
if(TARGET dinemo_mesa_ref)
  dinemo_add_test(test_render_mesa
    SOURCES test_conformance_mesa.cpp
    LIBS dinemo_mesa_ref ${_libs})
  target_compile_definitions(test_render_mesa PRIVATE ${_defs})
endif()

if(TARGET dinemo::io)
  dinemo_add_test(test_render_io SOURCES test_real_image.cpp test_cli_render.cpp LIBS dinemo::io)
  if(TARGET dinemo_cli)
    target_compile_definitions(test_render_io PRIVATE DINEMO_CLI_PATH="$<TARGET_FILE:dinemo_cli>")
    add_dependencies(test_render_io dinemo_cli)
  endif()
endif()
