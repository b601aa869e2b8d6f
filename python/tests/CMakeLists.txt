# pytest suite of the Python package: the module against the CLI and the C++ API (test_*.py).
# The comparisons with the CLI skip themselves where it is not built (DINEMO_BUILD_APPS=OFF).
set(_env "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR}/..")
if(TARGET dinemo_cli)
  list(APPEND _env "DINEMO_CLI=$<TARGET_FILE:dinemo_cli>")
endif()
# With DINEMO_SANITIZE_READERS the module links ASan (through dinemo::io), whose runtime must be
# loaded before the interpreter's first allocation: the test preloads the compiler's libasan, and
# its libstdc++ after it (ASan's __cxa_throw interceptor resolves the real one at start-up, and
# the interpreter does not load libstdc++ itself). Python's own allocations live until exit, so
# the leak checker is off for this test.
if(DINEMO_SANITIZE_READERS)
  set(_preload "")
  foreach(_lib libasan.so libstdc++.so)
    execute_process(COMMAND ${CMAKE_CXX_COMPILER} -print-file-name=${_lib}
                    OUTPUT_VARIABLE _path OUTPUT_STRIP_TRAILING_WHITESPACE)
    if(NOT IS_ABSOLUTE "${_path}" OR NOT EXISTS "${_path}")
      message(FATAL_ERROR "DINEMO_SANITIZE_READERS with DINEMO_BUILD_PYTHON: the compiler names no ${_lib} ('${_path}')")
    endif()
    string(APPEND _preload " ${_path}")
  endforeach()
  string(STRIP "${_preload}" _preload)
  list(APPEND _env "LD_PRELOAD=${_preload}" "ASAN_OPTIONS=detect_leaks=0:abort_on_error=1")
endif()
# A run that skips any case (no torch, no CLI) is reported to ctest as skipped (conftest.py), with
# the reasons listed (-rs).
list(APPEND _env "DINEMO_PYTEST_SKIP_RETURN_CODE=77")
add_test(NAME python_pytest
  COMMAND ${Python3_EXECUTABLE} -m pytest -q -rs -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(python_pytest PROPERTIES ENVIRONMENT "${_env}" TIMEOUT 600 SKIP_RETURN_CODE 77)
