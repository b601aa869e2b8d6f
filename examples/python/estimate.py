#!/usr/bin/env python3
"""Pose estimation over a feature-map dataset through the dinemo Python package.

    estimate.py --mesh N.glb --dataset DIR --out P.jsonl [options of `dinemo estimate`]

DIR is a dataset in the interchange layout (docs/formats.md): annotations.jsonl whose records
name (H, W, D) float32 .npy feature maps and, optionally, masks. The predictions file is the one
`dinemo estimate --dataset DIR --mesh N.glb --out P.jsonl` writes with the same options: the
same poses, scores and standard deviations bit for bit (only "time_ms" differs).
"""

import argparse
import sys

import dinemo

# `dinemo estimate` option -> PoseEstimator keyword.
ESTIMATOR_OPTIONS = {
    "likelihood": "likelihood",
    "optimizer": "optimizer",
    "cost": "cost",
    "init": "init_scoring",
    "levels": "pyramid_levels",
    "refine": "num_refine",
    "polish": "dense_polish_iterations",
    "polish_top": "polished_hypotheses",
    "polish_stall": "runner_up_stall_limit",
    "probe": "viewpoint_probe_degrees",
    "probe_rounds": "viewpoint_probe_rounds",
    "distance_reset": "distance_reset_factor",
    "descent": "coarse_descent_steps",
    "descent_step": "coarse_descent_degrees",
    "vs_minimizer": "vertex_score_minimizer",
    "init_stride": "init_vertex_stride",
    "threads": "num_threads",
}


def parse_args(argv):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dataset", required=True, help="dataset folder with annotations.jsonl and .npy feature maps")
    ap.add_argument("--mesh", help="neural mesh .glb (default: DIR/neural_mesh.glb)")
    ap.add_argument("--out", help="predictions .jsonl (default: DIR/predictions.jsonl)")
    ap.add_argument("--limit", type=int, default=0, help="only the first N records")
    ap.add_argument("--no-mask", action="store_true", help="ignore masks")
    ap.add_argument("--linear-gain", action="store_true",
                    help="vertex score without a mask: the linear gain instead of the clamped one")
    ap.add_argument("--refine-confusions", action="store_true",
                    help="also polish the winner's front/back and left/right confused viewpoints, "
                         "as they are and refined on the vertex score")
    ap.add_argument("--polish-silhouette", action="store_true",
                    help="with a mask: after each polish, a second one on the silhouette-smoothed loss")
    ap.add_argument("--polish-all", action="store_true",
                    help="polish every refined hypothesis on the exact loss, not only the best-scoring two")
    for flag in ESTIMATOR_OPTIONS:
        kind = str if flag in ("likelihood", "optimizer", "cost", "init", "vs_minimizer") else int
        kind = float if flag in ("probe", "distance_reset", "descent_step") else kind
        ap.add_argument("--" + flag.replace("_", "-"), type=kind, help="as in `dinemo estimate`")
    return ap.parse_args(argv)


def estimator_options(a):
    """The estimator's keywords: `dinemo estimate`'s defaults where a flag is not given."""
    kw = {key: getattr(a, flag) for flag, key in ESTIMATOR_OPTIONS.items() if getattr(a, flag) is not None}
    kw.setdefault("num_threads", 1)  # the CLI's --threads default
    if a.linear_gain:
        kw["clamp_unmasked_gain"] = False
    if a.refine_confusions:
        kw["refine_confusions"] = True
    if a.polish_silhouette:
        kw["silhouette_polish"] = True
    if a.polish_all:
        kw["polished_hypotheses"] = kw.get("num_refine", 1)
    return kw


def main(argv=None):
    a = parse_args(sys.argv[1:] if argv is None else argv)
    ds = dinemo.read_dataset(a.dataset)
    nm = dinemo.load_neural_mesh(a.mesh or ds.resolve("neural_mesh.glb"))
    estimator = dinemo.PoseEstimator(**estimator_options(a))
    records = ds.records[: a.limit] if a.limit > 0 else ds.records
    predictions = []
    for r in records:
        if not r.features:
            sys.exit(f"{a.dataset}: record '{r.id}' names no feature map (this script reads .npy datasets)")
        # The record's map and mask at its size, read as every dinemo command reads them.
        inp = dinemo.load_record_input(ds, r, use_mask=not a.no_mask)
        est = estimator.estimate(nm, inp.features, inp.camera, inp.mask)
        if est.status != "ok":
            print(f"estimate.py: warning: {r.id}: {est.status}", file=sys.stderr)
        predictions.append(dinemo.Prediction(r.id, est))
    out = a.out or ds.resolve("predictions.jsonl")
    dinemo.write_predictions(out, predictions)
    ms = sum(p.time_ms for p in predictions) / max(1, len(predictions))
    print(f"estimated {len(predictions)} poses ({ms:.1f} ms/image) -> {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
