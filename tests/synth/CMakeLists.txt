dinemo_add_test(test_synth
  SOURCES test_synth_core.cpp test_synth_features.cpp test_synth_cars.cpp)
# The dataset-layout tests run the CLI's writer code (apps/dinemo/synth_write.hpp) through dinemo::io.
if(TARGET dinemo::io)
  dinemo_add_test(test_synth_dataset SOURCES test_dataset_io.cpp LIBS dinemo::io)
  target_include_directories(test_synth_dataset PRIVATE ${PROJECT_SOURCE_DIR}/apps/dinemo)
endif()
