#pragma once
/// \file
/// Umbrella header of backbone/: native backbones — CNNs read from TF.js layers models (the
/// reader, the convolution kernels, the graph forward, the FeatureExtractor over them) and the
/// readers of `.pth` / `.safetensors` weight checkpoints. Compiled target `dinemo::backbone`.

#include "dinemo/backbone/checkpoint.hpp"
#include "dinemo/backbone/cnn_graph.hpp"
#include "dinemo/backbone/cnn_kernels.hpp"
#include "dinemo/backbone/dinov2.hpp"
#include "dinemo/backbone/feature_pca.hpp"
#include "dinemo/backbone/forward_progress.hpp"
#include "dinemo/backbone/gemm.hpp"
#include "dinemo/backbone/sha256.hpp"
#include "dinemo/backbone/tfjs_cnn_extractor.hpp"
#include "dinemo/backbone/tfjs_model.hpp"
