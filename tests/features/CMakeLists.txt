set(_libs)
set(_defs)
if(TARGET dinemo::io)
  list(APPEND _libs dinemo::io)
  list(APPEND _defs DINEMO_TEST_WITH_IO=1)
endif()
dinemo_add_test(test_features SOURCES test_classical_extractor.cpp test_npy_features.cpp LIBS ${_libs})
target_compile_definitions(test_features PRIVATE ${_defs})

# The concept gives a readable error: compile a TU whose type lacks Stride() and check the
# diagnostic names the concept; the same TU with Stride() must compile (so the failure is the
# concept's, not a broken include).
set(_incs "$<JOIN:${PROJECT_SOURCE_DIR}/include;$<TARGET_PROPERTY:Eigen3::Eigen,INTERFACE_INCLUDE_DIRECTORIES>,|>")
foreach(mode good bad)
  add_test(NAME features.concept_error_${mode}
    COMMAND ${CMAKE_COMMAND} -DCXX=${CMAKE_CXX_COMPILER}
      -DSRC=${CMAKE_CURRENT_SOURCE_DIR}/concept_fail/not_an_extractor.cpp "-DINCS=${_incs}" -DMODE=${mode}
      -P ${CMAKE_CURRENT_SOURCE_DIR}/concept_fail/concept_fail.cmake)
endforeach()
