#!/usr/bin/env python3
"""PCA oracle for tests/backbone/test_feature_pca.cpp: reads X (N, D) float32 from DIR/x.f32 and
writes the mean, the top-K principal directions (D, K; signed so that each column's entry of
largest magnitude is positive), their variances (population covariance, ddof = 0) and the
projection of X, all float64, computed with numpy's eigh.

Usage: /usr/bin/python3 tests/oracles/numpy_pca.py DIR N D K
"""
import os
import sys

import numpy as np


def main():
    d, n, dim, k = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
    x = np.fromfile(os.path.join(d, "x.f32"), dtype="<f4").astype(np.float64).reshape(n, dim)
    mean = x.mean(axis=0)
    c = x - mean
    w, v = np.linalg.eigh(c.T @ c / n)
    order = np.argsort(w)[::-1][:k]
    basis, var = v[:, order], w[order]
    for j in range(k):
        if basis[np.argmax(np.abs(basis[:, j])), j] < 0:
            basis[:, j] = -basis[:, j]
    for name, a in (("mean", mean), ("basis", basis), ("var", var), ("proj", c @ basis)):
        np.ascontiguousarray(a).astype("<f8").tofile(os.path.join(d, name + ".f64"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
