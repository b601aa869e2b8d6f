#!/usr/bin/env python3
"""From a PyTorch backbone to poses: features -> zero-shot training -> estimation -> overlays.

A starting point for PyTorch users, in cells (`# %%`) that an editor runs one by one. Any
torch.nn.Module that maps an image to a dense feature map becomes the extractor; dinemo learns
the category's neural mesh from unlabeled images and the category's CAD model(s), and estimates
poses by render-and-compare.

    torch_pipeline.py --dataset DIR --reference CAD.glb --out OUT [--checkpoint dinov2_vits14.pth]

DIR is an image dataset in the interchange layout (docs/formats.md; `dinemo synth-cars` writes
one): annotations.jsonl with images, masks and, for the evaluation only, poses. Without
--checkpoint the backbone is a small DINOv2-architecture ViT with seeded weights
(scripts/export_dinov2_onnx.py holds the architecture), which runs anywhere but knows nothing.
"""

# %% Imports and arguments
import argparse
import os
import sys

import numpy as np
import torch

import dinemo

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "scripts"))
import export_dinov2_onnx as dinov2  # noqa: E402  (the official DINOv2 architecture in torch)

ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
ap.add_argument("--dataset", required=True)
ap.add_argument("--reference", required=True, nargs="+", help="CAD model(s) of the category")
ap.add_argument("--out", required=True)
ap.add_argument("--checkpoint", help="an official DINOv2 .pth (default: a seeded ViT)")
ap.add_argument("--epochs", type=int, default=20)
ap.add_argument("--test", type=int, default=4, help="the last N records are held out for estimation")
ap.add_argument("--device", default="cpu")
args = ap.parse_args()
os.makedirs(args.out, exist_ok=True)
torch.set_num_threads(max(1, os.cpu_count() or 1))

# %% 1. The backbone: a torch module as a dinemo.Extractor
# The extractor is any callable image (H, W, 3) uint8 -> (H // stride, W // stride, D) float32.
# dinemo calls it without holding its own locks and takes the GIL only for the call, so the
# module may run on any device; the result must come back as a numpy array.
if args.checkpoint:
    model = dinov2.load_checkpoint(args.checkpoint, registers=0)
    identity = "torch-dinov2:" + os.path.basename(args.checkpoint)
else:
    model = dinov2.DinoVisionTransformer(64, 2, 2, pos_patches=16)
    dinov2.random_init(model, seed=0)
    identity = "torch-dinov2:seeded-64x2"
model = model.eval().to(args.device)
mean = torch.tensor(dinov2.MEAN, device=args.device).view(1, 3, 1, 1)
std = torch.tensor(dinov2.STD, device=args.device).view(1, 3, 1, 1)


def features(image: np.ndarray) -> np.ndarray:
    x = torch.from_numpy(image).to(args.device).float().permute(2, 0, 1)[None] / 255.0
    with torch.no_grad():
        f = model(((x - mean) / std).contiguous())[0]          # (D, h, w) patch tokens
        f = torch.nn.functional.normalize(f, dim=0)            # unit features, as the likelihood expects
    return f.permute(1, 2, 0).cpu().numpy()                    # (h, w, D)


extractor = dinemo.Extractor(features, stride=dinov2.PATCH, identity=identity)

# %% 2. Training images: features of the unlabeled images (poses are not used)
ds = dinemo.read_dataset(args.dataset)
train_records, test_records = ds.records[: -args.test], ds.records[-args.test:]
images = [dinemo.TrainingImage.from_record(ds, r, extractor) for r in train_records]
# Precomputed features work as well: dinemo.TrainingImage(feature_array, camera, stride, mask=...).
print(f"{len(images)} training images, feature maps {images[0].features.shape}")

# %% 3. The template and its features from the CAD model(s), rendered from 36 views
references = [dinemo.read_textured_mesh(p) for p in args.reference]
template = dinemo.cuboid_template(*dinemo.coverage_box([r.mesh for r in references]), 1000)
template_features = dinemo.build_template_features(template, images[0].camera, extractor, references=references)

# %% 4. Zero-shot training with DINeMo's bidirectional pseudo-labels
quality = dinemo.measure_pseudo_labels(images, template, template_features)
if quality["images"]:
    print(f"pseudo-labels within 8 px: raw {quality['raw']:.3f}, bidirectional {quality['bidirectional']:.3f}")
losses = []
mesh = dinemo.learn_neural_mesh(images, template, template_features, epochs=args.epochs, batch=8,
                                category=os.path.splitext(os.path.basename(args.reference[0]))[0],
                                on_step=lambda s: losses.append(s["loss"]))
print(f"trained: loss {losses[0]:.3f} -> {losses[-1]:.3f}; the mesh records backbone '{mesh.backbone}'")
dinemo.save_neural_mesh(os.path.join(args.out, "neural_mesh.glb"), mesh)

# %% 5. Estimation on the held-out images, and their evaluation
estimator = dinemo.PoseEstimator(num_refine=3)
predictions = []
for r in test_records:
    image = dinemo.read_image(ds.resolve(r.image))
    mask = dinemo.read_image(ds.resolve(r.mask), channels=1) if r.mask else None
    est = estimator.estimate_image(mesh, image, r.camera, extractor, mask=mask)
    predictions.append(dinemo.Prediction(r.id, est))
    # %% 6. An overlay: the mesh's wireframe at the estimate, estimated (bright) and true axes
    dinemo.write_png(os.path.join(args.out, f"pose_{r.id}.png"),
                     dinemo.draw_pose(image, mesh.mesh, est.pose, r.camera, true_pose=r.pose))
dinemo.write_predictions(os.path.join(args.out, "predictions.jsonl"), predictions)
truth = [dinemo.PoseRecord(r.id, r.viewpoint, r.level) for r in test_records if r.has_pose]
if truth:
    ev = dinemo.evaluate_poses(truth, predictions)["overall"]
    print(f"held-out Acc@pi/6 {ev['acc_pi_6']:.3f}, Acc@pi/18 {ev['acc_pi_18']:.3f}, MedErr {ev['median_deg']:.1f} deg")
print(f"wrote {args.out}/neural_mesh.glb, predictions.jsonl and {len(predictions)} overlays")
