# dinemo_sanitize_reader(target [SOURCES src...]): the code that parses untrusted bytes
# (dinemo::io, the checkpoint and model readers of dinemo::backbone, the fuzz replays) keeps every
# sanitizer check the build can give it. SOURCES limits the instrumentation to those files of the
# target (the others compute on what was read).
#  - DINEMO_SANITIZE_READERS=ON: those files alone are compiled with ASan and UBSan (alignment and
#    null included; no vptr check, which costs compile time and guards no parsing; no recovery) at
#    -O1 in an otherwise unsanitized build, and everything that links the target gets the
#    sanitizer runtimes. scripts/test builds its Release suite this way, so that every test, the
#    CLI's included, reads its files through instrumented readers. Not for installing.
#  - A build sanitized as a whole (CMAKE_CXX_FLAGS with -fsanitize=undefined) drops UBSan's
#    alignment and null checks for compile time (scripts/test); the readers get them back.
option(DINEMO_SANITIZE_READERS
       "Compile the file readers (dinemo::io, dinemo::backbone's, the fuzz replays) with ASan+UBSan (a test configuration)" OFF)
function(dinemo_sanitize_reader target)
  cmake_parse_arguments(S "" "" "SOURCES" ${ARGN})
  if(DINEMO_SANITIZE_READERS)
    if(NOT CMAKE_CXX_COMPILER_ID MATCHES "GNU|Clang")
      message(FATAL_ERROR "DINEMO_SANITIZE_READERS needs GCC or Clang")
    endif()
    set(_flags -O1 -fsanitize=address,undefined -fno-sanitize=vptr -fno-sanitize-recover=undefined
               -fno-omit-frame-pointer)
    if(S_SOURCES)
      set_property(SOURCE ${S_SOURCES} APPEND PROPERTY COMPILE_OPTIONS ${_flags})
    else()
      target_compile_options(${target} PRIVATE ${_flags})
    endif()
    # Eigen picks its aligned-allocation scheme from __SANITIZE_ADDRESS__ (plain malloc without
    # ASan, a pointer stored before the block with it), so TUs with and without ASan would free
    # each other's blocks wrongly. The sanitized TUs keep the scheme of the rest of the build and
    # of the system's Ceres: ASan's malloc returns 16-byte-aligned blocks, as Eigen needs here.
    target_compile_definitions(${target} PRIVATE EIGEN_MALLOC_ALREADY_ALIGNED=1)
    get_target_property(_type ${target} TYPE)
    if(_type STREQUAL "EXECUTABLE")
      target_link_options(${target} PRIVATE -fsanitize=address,undefined)
    else()
      target_link_options(${target} INTERFACE -fsanitize=address,undefined)
    endif()
  elseif(CMAKE_CXX_FLAGS MATCHES "-fsanitize=[a-z,]*undefined")
    target_compile_options(${target} PRIVATE -fsanitize=alignment,null)
  endif()
endfunction()
