#pragma once
/// \file
/// dinemo::onnx — ONNX backbones and segmenters through OpenCV DNN (link dinemo::onnx).
#include "dinemo/onnx/onnx_extractor.hpp"
#include "dinemo/onnx/onnx_segmenter.hpp"
#include "dinemo/onnx/preprocess.hpp"
#include "dinemo/onnx/segmentation.hpp"
