# dinemo::dinemo_static and dinemo::ceres_static: the static-library mode (core/config.hpp).
# The same headers, with DINEMO_STATIC_LIBRARY defined for every user: the heavy definitions
# (*.ipp) are compiled here once, for the configurations the explicit instantiations below name,
# instead of in every translation unit that includes them.
add_library(dinemo_static STATIC render.cpp train.cpp)
add_library(dinemo::dinemo_static ALIAS dinemo_static)
set_target_properties(dinemo_static PROPERTIES EXPORT_NAME dinemo_static POSITION_INDEPENDENT_CODE ON)
target_link_libraries(dinemo_static PUBLIC dinemo)
target_compile_definitions(dinemo_static PUBLIC DINEMO_STATIC_LIBRARY)
dinemo_strict_warnings(dinemo_static)

if(TARGET dinemo_ceres)
  add_library(dinemo_ceres_static STATIC pose_estimator.cpp)
  add_library(dinemo::ceres_static ALIAS dinemo_ceres_static)
  set_target_properties(dinemo_ceres_static PROPERTIES EXPORT_NAME ceres_static POSITION_INDEPENDENT_CODE ON)
  target_link_libraries(dinemo_ceres_static PUBLIC dinemo_ceres dinemo_static)
  dinemo_strict_warnings(dinemo_ceres_static)
endif()
