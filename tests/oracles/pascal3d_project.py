"""PASCAL3D+ projection oracle (numpy), written from the convention in docs/method.md §2.

usage: pascal3d_project.py MODEL.off ANNOTATION.json
Prints the bounding box "umin vmin umax vmax" (original-image pixels, %.12f) of all projected
vertices. Convention (angles in radians as in NeMo's annotations):
  C = d (cos e sin a, -cos e cos a, sin e);  R = Rx(-(pi/2 - e)) Rz(-a);  Xc = R (X - C)
  u = M f Xc_x / (-Xc_z),  v = M f Xc_y / (-Xc_z);  rotate (u, v) in-plane by theta;
  v = -v;  add (px, py).
"""
import json
import sys

import numpy as np


def read_off_vertices(path):
    with open(path) as f:
        lines = [ln.split("#", 1)[0].strip() for ln in f]
    lines = [ln for ln in lines if ln]
    assert lines[0].endswith("OFF")
    nv = int(lines[1].split()[0])
    return np.array([[float(x) for x in ln.split()[:3]] for ln in lines[2:2 + nv]])


def rz(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def rx(t):
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def main():
    x = read_off_vertices(sys.argv[1])
    with open(sys.argv[2]) as f:
        ann = json.load(f)
    a, e, t, d = ann["azimuth"], ann["elevation"], ann["theta"], ann["distance"]
    m, fo = ann["viewport"], ann["focal"]
    px, py = ann["principal"]
    c = d * np.array([np.cos(e) * np.sin(a), -np.cos(e) * np.cos(a), np.sin(e)])
    r = rx(-(np.pi / 2 - e)) @ rz(-a)
    xc = (x - c) @ r.T
    uv = np.stack([m * fo * xc[:, 0] / -xc[:, 2], m * fo * xc[:, 1] / -xc[:, 2]], axis=1)
    r2 = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    uv = uv @ r2.T
    uv[:, 1] = -uv[:, 1]
    uv += np.array([px, py])
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    print(f"{lo[0]:.12f} {lo[1]:.12f} {hi[0]:.12f} {hi[1]:.12f}")


if __name__ == "__main__":
    main()
