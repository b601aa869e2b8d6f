# Fuzz targets of the untrusted-input loaders (README.md). Each target source is built twice:
#  - fuzz_replay_<name> (every build): a plain executable whose main() runs the target once on
#    every seed of corpus/<name>; the ctest test fuzz_replay_<name> runs it.
#  - fuzz_<name> (DINEMO_BUILD_FUZZERS, Clang): the libFuzzer executable that run_fuzzers.sh runs.
if(NOT DINEMO_HAVE_IO OR NOT DINEMO_HAVE_BACKBONE)
  message(STATUS "dinemo: tests/fuzz needs dinemo::io and dinemo::backbone; not built")
  return()
endif()

set(DINEMO_FUZZ_TARGETS
  off obj gltf neural_mesh npy npz image dataset predictions nemo_annotation pascal3d_mat
  training_checkpoint torch_checkpoint safetensors)

if(NOT DINEMO_BUILD_FUZZERS)
  add_library(dinemo_fuzz_replay_main STATIC replay_main.cpp)
  dinemo_strict_warnings(dinemo_fuzz_replay_main)
endif()
foreach(t IN LISTS DINEMO_FUZZ_TARGETS)
  set(_lib dinemo::io)
  if(t MATCHES "^(torch_checkpoint|safetensors)$")
    set(_lib dinemo::backbone)
  endif()
  if(DINEMO_BUILD_FUZZERS)
    add_executable(fuzz_${t} fuzz_${t}.cpp)
    target_link_libraries(fuzz_${t} PRIVATE ${_lib})
    target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer,address,undefined)
    target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  else()
    add_executable(fuzz_replay_${t} fuzz_${t}.cpp)
    target_link_libraries(fuzz_replay_${t} PRIVATE ${_lib} dinemo_fuzz_replay_main)
    dinemo_strict_warnings(fuzz_replay_${t})
    dinemo_sanitize_reader(fuzz_replay_${t})
    add_test(NAME fuzz_replay_${t}
             COMMAND fuzz_replay_${t} ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${t})
  endif()
endforeach()
