# dinemo::onnx — OpenCV DNN adapter: ONNX backbones as FeatureExtractors, ONNX segmenters.
# OpenCV stays behind src/onnx/ (the public headers do not include it), so its headers, which
# break -Werror under C++20, are only seen here, and as SYSTEM.
add_library(dinemo_onnx STATIC net.cpp onnx_extractor.cpp onnx_segmenter.cpp)
add_library(dinemo::onnx ALIAS dinemo_onnx)
set_target_properties(dinemo_onnx PROPERTIES EXPORT_NAME onnx POSITION_INDEPENDENT_CODE ON)
target_include_directories(dinemo_onnx SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_link_libraries(dinemo_onnx PUBLIC dinemo PRIVATE opencv_core opencv_imgproc opencv_dnn)
dinemo_strict_warnings(dinemo_onnx)
dinemo_unity_build(dinemo_onnx)
