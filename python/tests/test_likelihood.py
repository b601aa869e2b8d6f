"""The exact loss on its own: against the estimator's loss at its estimate (the C++ API's own
value), and its gradient against central differences of the loss along Exp(xi) T, the twist
exponential computed with numpy."""

import json
import math

import numpy as np
import pytest

import dinemo


def records(dataset):
    with open(dataset / "annotations.jsonl") as f:
        return [json.loads(line) for line in f]


def exp_se3(xi):
    """Exp of the twist xi = (rho, phi): (exp([phi]x), V(phi) rho), Rodrigues' formulas."""
    rho, phi = xi[:3], xi[3:]
    th = np.linalg.norm(phi)
    K = np.array([[0, -phi[2], phi[1]], [phi[2], 0, -phi[0]], [-phi[1], phi[0], 0]])
    if th < 1e-12:
        R, V = np.eye(3) + K, np.eye(3) + 0.5 * K
    else:
        R = np.eye(3) + math.sin(th) / th * K + (1 - math.cos(th)) / th**2 * K @ K
        V = np.eye(3) + (1 - math.cos(th)) / th**2 * K + (th - math.sin(th)) / th**3 * K @ K
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, V @ rho
    return T


@pytest.fixture(scope="module")
def scene(dataset):
    r = records(dataset)[0]
    nm = dinemo.load_neural_mesh(dataset / "neural_mesh.glb")
    f = np.load(dataset / r["features"])
    cam = dinemo.PinholeCamera(r["fx"], r["fy"], r["cx"], r["cy"])
    return nm, f, cam, dataset


def dataset_of(scene):
    return scene[3]


def test_loss_at_estimate_equals_estimators(scene):
    nm, f, cam = scene[:3]
    est = dinemo.PoseEstimator().estimate(nm, f, cam)
    L = dinemo.Likelihood(nm, f, cam)
    assert L.loss(est.pose) == pytest.approx(est.loss, rel=1e-9, abs=1e-12)
    # With a mask (the template's silhouette at the true viewpoint): the estimator's masked loss.
    r = records(dataset_of(scene))[0]
    mask = dinemo.rasterize(nm.mesh, dinemo.PinholeCamera(cam.fx, cam.fy, cam.cx, cam.cy, f.shape[1], f.shape[0]),
                            dinemo.Viewpoint(r["azimuth"], r["elevation"], r["theta"], r["distance"])).mask
    masked = dinemo.PoseEstimator().estimate(nm, f, cam, mask=mask)
    Lm = dinemo.Likelihood(nm, f, cam, mask=mask)
    assert Lm.loss(masked.pose) == pytest.approx(masked.loss, rel=1e-9, abs=1e-12)
    nemo = dinemo.Likelihood(nm, f, cam, likelihood="nemo")
    assert nemo.loss(est.pose) != L.loss(est.pose)


def test_gradient_agrees_with_finite_differences(scene):
    nm, f, cam = scene[:3]
    r_pose = dinemo.viewpoint_to_pose(dinemo.Viewpoint(0.9, 0.25, 0.05, 5.2))
    L = dinemo.Likelihood(nm, f, cam)
    value, grad = L.loss_and_gradient(r_pose)
    # The two evaluations accumulate in different orders: equal to rounding.
    assert value == pytest.approx(L.loss(r_pose), rel=1e-7) and grad.shape == (6,)
    # The gradient holds the faces of T (core/se3.hpp's twist at a fixed raster); differences of
    # the loss also see the silhouette move, so they agree in direction, not in every digit.
    h = 1e-6
    fd = np.array([(L.loss(exp_se3(h * e) @ r_pose) - L.loss(exp_se3(-h * e) @ r_pose)) / (2 * h)
                   for e in np.eye(6)])
    assert np.linalg.norm(grad) > 1e-3
    assert grad @ fd / (np.linalg.norm(grad) * np.linalg.norm(fd)) > 0.99


def test_likelihood_errors(scene):
    nm, f, cam = scene[:3]
    with pytest.raises(ValueError, match="D = 8 but the neural mesh has 16"):
        dinemo.Likelihood(nm, np.ascontiguousarray(f[:, :, :8]), cam)
    with pytest.raises(ValueError, match="must be one of dinemo, nemo"):
        dinemo.Likelihood(nm, f, cam, likelihood="x")
    with pytest.raises(dinemo.Error, match="kappa must be finite and > 0"):
        dinemo.Likelihood(nm, f, cam, kappa=0.0)
    with pytest.raises(ValueError, match="not a rotation"):
        dinemo.Likelihood(nm, f, cam).loss(np.eye(4) * 2)
