"""numpy oracle for dinemo's .npy reader/writer.

  npy_oracle.py write DIR   writes reference arrays (every dtype, C and Fortran order, format
                            1.0 and 2.0) whose values are a known function of the C-order index
  npy_oracle.py check DIR   loads the files dinemo wrote (cpp_*.npy) with numpy and checks them

Values: element with C-order flat index k of an array named NAME is value(NAME, k) below.
"""
import sys

import numpy as np
from numpy.lib import format as npformat

SHAPES = {"s0": (), "s1": (7,), "s2": (3, 5), "s3": (2, 3, 4)}
DTYPES = ["<f4", "<f8", "<i4", "|u1", "<i8", "<u2"]


def values(dtype, shape):
    n = int(np.prod(shape)) if shape else 1
    k = np.arange(n, dtype=np.float64)
    if dtype.startswith("<f"):
        v = (k - 3.25) * 0.1 + 1.0 / 3.0  # non-terminating binary fractions
    elif dtype == "|u1":
        v = (k * 37) % 256
    elif dtype == "<u2":
        v = (k * 4099) % 65536
    else:
        v = (k - n // 2) * 1000003
    return v.astype(dtype).reshape(shape)


def write(d):
    for dt in DTYPES:
        for sname, shape in SHAPES.items():
            a = values(dt, shape)
            tag = dt[1:]
            np.save(f"{d}/c_{tag}_{sname}.npy", a)
            fa = np.asfortranarray(a) if a.ndim else a  # asfortranarray makes 0-d arrays 1-d
            np.save(f"{d}/f_{tag}_{sname}.npy", fa)
            with open(f"{d}/v2_{tag}_{sname}.npy", "wb") as f:
                npformat.write_array(f, fa, version=(2, 0))
    # Feature maps: (H, W, D), (1, H, W, D), (D, H, W) float32 / float64.
    fm = values("<f4", (4, 5, 3))
    np.save(f"{d}/fm_hwd.npy", fm)
    np.save(f"{d}/fm_bhwd.npy", fm[None])
    np.save(f"{d}/fm_dhw.npy", np.ascontiguousarray(fm.transpose(2, 0, 1)))
    np.save(f"{d}/fm_bdhw_f8.npy", np.ascontiguousarray(fm.transpose(2, 0, 1)[None]).astype(np.float64))
    np.save(f"{d}/big_i8.npy", np.array([2**60 + 1], dtype=np.int64))  # not a float64
    np.save(f"{d}/be_f4.npy", np.arange(3, dtype=">f4"))
    np.save(f"{d}/str.npy", np.array("n02958343_2202"))
    print("wrote", d)


def check(d):
    bad = 0
    for dt in DTYPES:
        for sname, shape in SHAPES.items():
            path = f"{d}/cpp_{dt[1:]}_{sname}.npy"
            a = np.load(path)
            want = values(dt, shape)
            if a.dtype != np.dtype(dt) or a.shape != want.shape or not np.array_equal(a, want):
                print("MISMATCH", path, a.dtype, a.shape)
                bad += 1
    fm = np.load(f"{d}/cpp_featuremap.npy")
    want = values("<f4", (4, 5, 3))
    if fm.dtype != np.float32 or fm.shape != (4, 5, 3) or not np.array_equal(fm, want):
        print("MISMATCH cpp_featuremap.npy", fm.dtype, fm.shape)
        bad += 1
    print("checked", d, "bad =", bad)
    return 1 if bad else 0


if __name__ == "__main__":
    mode, d = sys.argv[1], sys.argv[2]
    sys.exit(write(d) if mode == "write" else check(d))
