# dinemo_unity_build(target): compile the target's sources as one unity TU when DINEMO_UNITY_BUILD
# is on. Most of a clean build's time goes into instantiating the same Eigen, Ceres, CLI11 and
# Catch2 code once per source file; a unity TU instantiates it once per target. Sources with their
# own *_IMPLEMENTATION defines opt out with SKIP_UNITY_BUILD_INCLUSION; CMake also leaves out any
# source with compile options of its own, so options that a whole unit group needs are set on
# the target. A target may split its sources into groups (UNITY_BUILD_MODE GROUP). Sources must
# not rely on file-local names being unique across the group (each CLI command has its own
# namespace).
option(DINEMO_UNITY_BUILD "Build the CLI, the compiled libraries and the tests as unity TUs" ON)
function(dinemo_unity_build target)
  if(DINEMO_UNITY_BUILD)
    set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
  endif()
endfunction()
