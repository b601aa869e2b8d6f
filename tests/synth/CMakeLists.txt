# The dataset-layout tests write datasets as the CLI does (synth/synth_dataset.hpp into an
# io::DatasetWriter), so they need dinemo::io; with it they join the room's executable, which then
# parses the simulators' headers once.
set(_sources test_synth_core.cpp test_synth_features.cpp test_synth_cars.cpp)
set(_libs "")
if(TARGET dinemo::io)
  list(APPEND _sources test_dataset_io.cpp)
  list(APPEND _libs dinemo::io)
endif()
dinemo_add_test(test_synth SOURCES ${_sources} LIBS ${_libs})
