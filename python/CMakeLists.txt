# The Python package `dinemo` (docs/python.md): the pybind11 extension dinemo._dinemo and the
# pure-Python package around it. It links the compiled static targets, so its own translation
# units bind and convert and instantiate none of the heavy templates.
if(NOT DINEMO_HAVE_IO OR NOT DINEMO_HAVE_CERES OR NOT DINEMO_BUILD_STATIC)
  message(STATUS "dinemo: the Python package needs dinemo::io, Ceres and DINEMO_BUILD_STATIC; it is not built")
  return()
endif()

# Debian's interpreter (its python3-numpy and python3-pytest), not whichever python3 comes first
# on PATH; pass -DPython3_EXECUTABLE=... for another.
if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
  set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python interpreter of the dinemo package")
endif()
find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
set(PYBIND11_FINDPYTHON ON)
find_package(pybind11 2.10 CONFIG REQUIRED)

# The build tree mirrors the installed package: <build>/python/dinemo/{__init__.py, _dinemo.*.so},
# so PYTHONPATH=<build>/python imports it.
set(DINEMO_PYTHON_PACKAGE_DIR "${CMAKE_CURRENT_BINARY_DIR}/dinemo")
pybind11_add_module(dinemo_python MODULE NO_EXTRAS
  src/module.cpp src/bind_geometry.cpp src/bind_raster.cpp src/bind_estimate.cpp
  src/bind_features.cpp src/bind_data.cpp src/bind_train.cpp src/bind_likelihood.cpp)
set_target_properties(dinemo_python PROPERTIES
  OUTPUT_NAME _dinemo
  LIBRARY_OUTPUT_DIRECTORY "${DINEMO_PYTHON_PACKAGE_DIR}"
  CXX_VISIBILITY_PRESET hidden)
target_link_libraries(dinemo_python PRIVATE ${DINEMO_LINK_CERES} ${DINEMO_LINK_CORE} dinemo::io)
# The native backbones (dinemo.dinov2_extractor) where dinemo::backbone is built.
if(DINEMO_HAVE_BACKBONE)
  target_sources(dinemo_python PRIVATE src/bind_backbone.cpp)
  target_link_libraries(dinemo_python PRIVATE dinemo::backbone)
  target_compile_definitions(dinemo_python PRIVATE DINEMO_PYTHON_WITH_BACKBONE=1)
endif()
dinemo_strict_warnings(dinemo_python)
# Two unity TUs (cmake/DinemoUnity.cmake) instead of nine: each unit parsed pybind11, numpy's
# casters and the bound headers again.
dinemo_unity_build(dinemo_python)
if(DINEMO_UNITY_BUILD)
  set_target_properties(dinemo_python PROPERTIES UNITY_BUILD_MODE GROUP)
  set_source_files_properties(src/module.cpp src/bind_train.cpp src/bind_estimate.cpp src/bind_raster.cpp
                              PROPERTIES UNITY_GROUP estimate)
  set_source_files_properties(src/bind_geometry.cpp src/bind_features.cpp src/bind_data.cpp src/bind_likelihood.cpp
                              src/bind_backbone.cpp PROPERTIES UNITY_GROUP data)
endif()

set(_py_sources dinemo/__init__.py)
foreach(_f IN LISTS _py_sources)
  configure_file(${_f} "${CMAKE_CURRENT_BINARY_DIR}/${_f}" COPYONLY)
endforeach()

# Installed as a site-packages tree below the prefix: PYTHONPATH=<prefix>/<this> imports it.
set(DINEMO_PYTHON_INSTALL_DIR
    "lib/python${Python3_VERSION_MAJOR}.${Python3_VERSION_MINOR}/site-packages"
    CACHE STRING "Install directory of the dinemo Python package, relative to the prefix")
if(DINEMO_INSTALL)
  install(TARGETS dinemo_python LIBRARY DESTINATION "${DINEMO_PYTHON_INSTALL_DIR}/dinemo" COMPONENT python)
  install(FILES ${_py_sources} DESTINATION "${DINEMO_PYTHON_INSTALL_DIR}/dinemo" COMPONENT python)
endif()

if(DINEMO_BUILD_TESTS)
  add_subdirectory(tests)
endif()
