set(_libs ${DINEMO_TEST_CERES_LIBS})
set(_defs ${DINEMO_TEST_CERES_DEFS})
if(TARGET dinemo::io)
  list(APPEND _libs dinemo::io)
  list(APPEND _defs DINEMO_TEST_WITH_IO=1)
endif()
dinemo_add_test(test_core
  SOURCES test_pose_camera.cpp test_viewpoint.cpp test_mesh.cpp test_cuboid.cpp test_rotation_metrics.cpp
          test_gemm.cpp test_dot.cpp test_se3.cpp test_mesh_symmetry.cpp test_error.cpp test_thread_pool.cpp
  LIBS ${_libs})
target_compile_definitions(test_core PRIVATE ${_defs})
