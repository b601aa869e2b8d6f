"""A torch.nn.Module as the backbone, end to end: a seeded DINOv2-architecture ViT (the official
architecture of scripts/export_dinov2_onnx.py) wrapped as a dinemo.Extractor drives template
features, training and estimation; checked against the same features given as arrays and against
the CLI on the saved mesh and feature map."""

import json
import math
import os
import sys

import numpy as np
import pytest

import dinemo
from conftest import run

torch = pytest.importorskip("torch")
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
ref = pytest.importorskip("export_dinov2_onnx")

DEG = 180.0 / math.pi


class ViTFeatures:
    """image (H, W, 3) uint8 -> (H // 14, W // 14, D) unit float32 features of a ViT."""

    def __init__(self, seed=0, dim=32):
        torch.set_num_threads(1)
        self.model = ref.DinoVisionTransformer(dim, 2, 2, pos_patches=16)
        ref.random_init(self.model, seed)
        self.model.eval()
        self.mean = torch.tensor(ref.MEAN).view(1, 3, 1, 1)
        self.std = torch.tensor(ref.STD).view(1, 3, 1, 1)

    def __call__(self, image):
        x = torch.from_numpy(image).float().permute(2, 0, 1)[None] / 255.0
        with torch.no_grad():
            f = self.model(((x - self.mean) / self.std).contiguous())[0]  # (D, h, w)
            f = torch.nn.functional.normalize(f, dim=0)
        return f.permute(1, 2, 0).numpy()  # a non-contiguous view: the extractor copies it once


@pytest.fixture(scope="module")
def vit():
    return ViTFeatures()


def test_torch_module_trains_and_estimates(cli, cars, vit, tmp_path):
    ex = dinemo.Extractor(vit, stride=14, identity="python:vit-s2-seed0")
    ds = dinemo.read_dataset(cars)
    images = [dinemo.TrainingImage.from_record(ds, r, ex) for r in ds.records]
    r0 = ds.records[0]
    assert images[0].features.shape == (r0.camera.height // 14, r0.camera.width // 14, 32)
    ref_mesh = dinemo.read_textured_mesh(cars / "reference_car.glb")
    templ = dinemo.cuboid_template(*dinemo.coverage_box([ref_mesh.mesh]), 600)
    tf = dinemo.build_template_features(templ, images[0].camera, ex, references=[ref_mesh],
                                        views=dinemo.default_template_views(6))
    assert tf.backbone == ex.identity and tf.dim == 32 and tf.num_views == 18
    losses = []
    nm = dinemo.learn_neural_mesh(images, templ, tf, epochs=3, batch=2, on_step=lambda s: losses.append(s["loss"]))
    assert nm.backbone == ex.identity and nm.feature_dim == 32 and len(losses) == 6
    assert all(math.isfinite(v) for v in losses)

    # The same features as arrays (the user's precomputed maps) give the same model.
    pre = []
    for r in ds.records:
        f = np.ascontiguousarray(vit(dinemo.read_image(ds.resolve(r.image))))
        m = dinemo.mask_to_feature_map(dinemo.read_image(ds.resolve(r.mask), channels=1), f.shape[1], f.shape[0])
        pre.append(dinemo.TrainingImage(f, r.camera, stride=14, mask=m, pose=r.pose, id=r.id))
    nm2 = dinemo.learn_neural_mesh(pre, templ, tf, epochs=3, batch=2)
    np.testing.assert_array_equal(nm2.vertex_features, nm.vertex_features)

    # Estimation through the module equals estimation on its saved feature map, here and in the CLI.
    image = dinemo.read_image(ds.resolve(r0.image))
    mask = dinemo.read_image(ds.resolve(r0.mask), channels=1)
    est = dinemo.PoseEstimator().estimate_image(nm, image, r0.camera, ex, mask=mask)
    assert est.status == "ok" and math.isfinite(est.score)
    feats = np.ascontiguousarray(vit(image))
    fcam = r0.camera.feature_map(14)
    fmask = dinemo.mask_to_feature_map(mask, feats.shape[1], feats.shape[0])
    again = dinemo.PoseEstimator().estimate(nm, feats, fcam, mask=fmask)
    assert (again.azimuth, again.elevation, again.theta, again.distance, again.score) == (
        est.azimuth, est.elevation, est.theta, est.distance, est.score)
    dinemo.save_neural_mesh(tmp_path / "vit.glb", nm)
    np.save(tmp_path / "f.npy", feats)
    dinemo.write_png(tmp_path / "m.png", fmask * 255)
    line = json.loads(run(cli, "estimate", "--mesh", tmp_path / "vit.glb", "--features", tmp_path / "f.npy",
                          "--mask", tmp_path / "m.png", "--camera",
                          f"{fcam.fx!r},{fcam.fy!r},{fcam.cx!r},{fcam.cy!r}"))
    assert est.azimuth * DEG == line["azimuth_deg"] and est.score == line["score"]
    assert est.distance == line["distance"] and list(est.covariance) == line["std_deg"]
    # The mesh records the module's identity: another extractor is refused.
    with pytest.raises(dinemo.Error, match="python:vit-s2-seed0"):
        dinemo.PoseEstimator().estimate_image(nm, image, r0.camera, dinemo.classical_extractor())


def test_native_dinov2_equals_torch_and_cli(cli, cars, tmp_path):
    """dinemo.dinov2_extractor on a seeded checkpoint: torch's features, and the CLI's poses."""
    if not hasattr(dinemo, "dinov2_extractor"):
        pytest.skip("the module was built without dinemo::backbone")
    torch.set_num_threads(1)
    model = ref.DinoVisionTransformer(64, 2, 1, pos_patches=16)  # heads = embed / 64, as the CLI assumes
    ref.random_init(model, 3)
    model.eval()
    torch.save(model.state_dict(), tmp_path / "vit.pth")
    native = dinemo.dinov2_extractor(tmp_path / "vit.pth")
    assert native.stride == 14 and native.dim == 64 and native.identity.startswith("dinov2:vit@")
    ds = dinemo.read_dataset(cars)
    r0 = ds.records[0]
    image = dinemo.read_image(ds.resolve(r0.image))
    x = torch.from_numpy(image).float().permute(2, 0, 1)[None] / 255.0
    mean, std = torch.tensor(ref.MEAN).view(1, 3, 1, 1), torch.tensor(ref.STD).view(1, 3, 1, 1)
    with torch.no_grad():
        t = torch.nn.functional.normalize(model(((x - mean) / std).contiguous())[0], dim=0).permute(1, 2, 0).numpy()
    f = native.extract(image)
    assert f.shape == t.shape == (image.shape[0] // 14, image.shape[1] // 14, 64)
    np.testing.assert_allclose(f, t, atol=2e-4)
    # A mesh trained on the native features; the CLI's estimate with --backbone dinov2: accepts it
    # (the same identity) and finds the same pose.
    images = [dinemo.TrainingImage.from_record(ds, r, native) for r in ds.records]
    ref_mesh = dinemo.read_textured_mesh(cars / "reference_car.glb")
    templ = dinemo.cuboid_template(*dinemo.coverage_box([ref_mesh.mesh]), 600)
    tf = dinemo.build_template_features(templ, images[0].camera, native, references=[ref_mesh],
                                        views=dinemo.default_template_views(6))
    nm = dinemo.learn_neural_mesh(images, templ, tf, epochs=1, batch=2)
    assert nm.backbone == native.identity
    dinemo.save_neural_mesh(tmp_path / "n.glb", nm)
    est = dinemo.PoseEstimator().estimate_image(nm, image, r0.camera, native)
    c = r0.camera
    line = json.loads(run(cli, "estimate", "--mesh", tmp_path / "n.glb", "--image", ds.resolve(r0.image),
                          "--camera", f"{c.fx!r},{c.fy!r},{c.cx!r},{c.cy!r}", "--backbone",
                          f"dinov2:{tmp_path / 'vit.pth'}"))
    assert est.azimuth * DEG == line["azimuth_deg"] and est.elevation * DEG == line["elevation_deg"]
    assert est.score == line["score"] and list(est.covariance) == line["std_deg"]
