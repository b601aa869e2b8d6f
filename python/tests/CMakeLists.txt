# pytest suite of the Python package: the module against the CLI and the C++ API (test_*.py).
add_test(NAME python_pytest
  COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(python_pytest PROPERTIES
  ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR}/..;DINEMO_CLI=$<TARGET_FILE:dinemo_cli>;DINEMO_DATA_DIR=${DINEMO_DATA_DIR}"
  TIMEOUT 600)
