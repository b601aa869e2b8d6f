#!/usr/bin/env python3
"""Checks example_onnx_features' .npy against the PyTorch reference of the same image.

  check_features.py OUT.npy TORCH.npy   (TORCH: (1, D, h, w) raw features; OUT: (h, w, D) normalised)
"""
import sys

import numpy as np

out = np.load(sys.argv[1])
ref = np.load(sys.argv[2])[0].transpose(1, 2, 0)
ref = ref / np.linalg.norm(ref, axis=-1, keepdims=True)
if out.shape != ref.shape or out.dtype != np.float32:
    sys.exit(f"{sys.argv[1]}: shape {out.shape} dtype {out.dtype}, expected {ref.shape} float32")
err = float(np.abs(out - ref).max())
print(f"max |example - torch| = {err:.3g}")
sys.exit(0 if err <= 1e-4 else 1)
