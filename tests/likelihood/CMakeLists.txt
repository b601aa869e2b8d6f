dinemo_add_test(test_likelihood
  SOURCES test_sampling.cpp test_vmf.cpp test_vertex_score.cpp
  LIBS ${DINEMO_TEST_CERES_LIBS})
target_compile_definitions(test_likelihood PRIVATE ${DINEMO_TEST_CERES_DEFS})
