dinemo_add_test(test_synth
  SOURCES test_synth_core.cpp test_synth_features.cpp test_synth_cars.cpp)
# The dataset-layout tests write datasets as the CLI does (synth/synth_dataset.hpp into an
# io::DatasetWriter), so they need dinemo::io.
if(TARGET dinemo::io)
  dinemo_add_test(test_synth_dataset SOURCES test_dataset_io.cpp LIBS dinemo::io)
endif()
