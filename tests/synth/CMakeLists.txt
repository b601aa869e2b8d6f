set(_libs)
set(_defs)
if(TARGET dinemo::io)
  list(APPEND _libs dinemo::io)
  list(APPEND _defs DINEMO_TEST_WITH_IO=1)
endif()
dinemo_add_test(test_synth
  SOURCES test_synth_core.cpp test_synth_features.cpp
  LIBS ${_libs})
target_compile_definitions(test_synth PRIVATE ${_defs})
