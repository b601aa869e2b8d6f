#!/usr/bin/env python3
"""The cost of calling the pose estimator through Python, on the car setting.

    PYTHONPATH=<build>/python python3 bench/python/python_overhead.py --cli <build>/apps/dinemo/dinemo

The car setting of bench_pose: simulated feature maps of NeMo's car crop (`dinemo synth-features`
defaults: 256 x 672 crop at stride 8, a 32 x 84 map, D = 128, the car cuboid of 1024 vertices,
masks given). Side by side in one process, per call:

- C++: `Estimate.milliseconds`, the time PoseEstimator::Estimate measures around itself (what
  `dinemo estimate` reports as time_ms);
- Python: the wall time of `PoseEstimator.estimate(...)` as the caller sees it (argument checks,
  the one copy of the feature map, the GIL release, the result object).

The overhead is their difference. The calls are interleaved over the images and repeated; the
table gives medians. A second table times `Extractor.extract` of the classical extractor called
natively and through a Python callable that wraps it (the callback's cost: the GIL, the image
array, the result's check and copy).

glibc's malloc returns large freed blocks to the system and maps fresh pages for the next ones,
which makes the timings depend on what else is allocated between calls; run once more with
MALLOC_MMAP_THRESHOLD_=268435456 MALLOC_TRIM_THRESHOLD_=268435456 to see the calls without it.
"""

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

import dinemo


def median(xs):
    return statistics.median(xs)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cli", help="the dinemo executable (writes the dataset when --dataset is not given)")
    ap.add_argument("--dataset", help="a synth-features dataset (default: 8 scenes written with --cli)")
    ap.add_argument("--repetitions", type=int, default=15)
    ap.add_argument("--polish", type=int, default=None, help="dense_polish_iterations (default: the estimator's)")
    a = ap.parse_args()
    tmp = None
    if not a.dataset:
        if not a.cli:
            sys.exit("give --dataset DIR or --cli DINEMO to write one")
        tmp = tempfile.TemporaryDirectory()
        a.dataset = os.path.join(tmp.name, "ds")
        subprocess.run([a.cli, "synth-features", "--out", a.dataset, "--count", "8", "--seed", "11"], check=True,
                       stdout=subprocess.DEVNULL)
    ds = dinemo.read_dataset(a.dataset)
    nm = dinemo.load_neural_mesh(ds.resolve("neural_mesh.glb"))
    inputs = [dinemo.load_record_input(ds, r) for r in ds.records]
    shape = inputs[0].features.shape
    options = {} if a.polish is None else {"dense_polish_iterations": a.polish}
    est = dinemo.PoseEstimator(**options)
    for inp in inputs:  # warm-up: workspaces sized, pages touched
        est.estimate(nm, inp.features, inp.camera, inp.mask)
    wall, inner, over = [], [], []
    for _ in range(a.repetitions):
        for inp in inputs:
            t0 = time.perf_counter()
            e = est.estimate(nm, inp.features, inp.camera, inp.mask)
            t = (time.perf_counter() - t0) * 1e3
            wall.append(t)
            inner.append(e.milliseconds)
            over.append(t - e.milliseconds)
    mw, mi, mo = median(wall), median(inner), median(over)
    print(f"car setting: {len(inputs)} maps {shape[0]} x {shape[1]} x {shape[2]}, {nm.num_vertices} vertices, "
          f"masks given, options {options or 'default'}; {a.repetitions} rounds, medians of {len(wall)} calls\n")
    print("| call | ms per estimate |\n| --- | --- |")
    print(f"| C++ `PoseEstimator::Estimate` (its own clock) | {mi:.3f} |")
    print(f"| Python `PoseEstimator.estimate` (caller's wall time) | {mw:.3f} |")
    print(f"| overhead per call (Python − C++) | {mo:.3f} ({100 * mo / mi:.2f} %) |\n")

    ex = dinemo.classical_extractor()
    cb = dinemo.Extractor(lambda image: ex.extract(image), stride=ex.stride, identity=ex.identity)
    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (256, 672, 3), dtype=np.uint8)
    ex.extract(image), cb.extract(image)
    native, callback = [], []
    for _ in range(2 * a.repetitions):  # interleaved, so that both see the same machine
        t0 = time.perf_counter()
        ex.extract(image)
        t1 = time.perf_counter()
        cb.extract(image)
        t2 = time.perf_counter()
        native.append((t1 - t0) * 1e3)
        callback.append((t2 - t1) * 1e3)
    mn, mc = median(native), median(callback)
    print("| classical extractor, 256 x 672 image | ms per image |\n| --- | --- |")
    print(f"| native `Extractor.extract` | {mn:.3f} |")
    print(f"| through a Python callable | {mc:.3f} |")
    print(f"| callback overhead | {mc - mn:.3f} ({100 * (mc - mn) / mn:.2f} %) |")
    if tmp:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
