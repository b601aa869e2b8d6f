"""Writes a PASCAL3D+-layout annotation .mat (scipy.io.savemat) for dinemo's ReadPascal3DMat test.

usage: write_pascal3d_mat.py OUT.mat
record.objects is a 1x3 struct array:
  1: car, fine azimuth/elevation present (and different coarse values that must be ignored)
  2: car, azimuth/elevation empty -> azimuth_coarse/elevation_coarse are the ones to use
  3: person without a viewpoint (empty)
Angles in DEGREES as PASCAL3D+ stores them.
"""
import sys

import numpy as np
import scipy.io

VP_FIELDS = ["azimuth_coarse", "elevation_coarse", "azimuth", "elevation", "distance", "focal",
             "px", "py", "theta", "error", "interval_azimuth", "interval_elevation",
             "num_anchor", "viewport"]


def viewpoint(az, el, az_c, el_c, theta, dist, px, py):
    vp = np.zeros((1, 1), dtype=[(f, "O") for f in VP_FIELDS])
    vals = dict(azimuth_coarse=az_c, elevation_coarse=el_c, azimuth=az, elevation=el, distance=dist,
                focal=1.0, px=px, py=py, theta=theta, error=0.0, interval_azimuth=0.0,
                interval_elevation=0.0, num_anchor=8.0, viewport=3000.0)
    for f in VP_FIELDS:
        v = vals[f]
        vp[0, 0][f] = np.zeros((0, 0)) if v is None else np.array([[float(v)]])
    return vp


def main():
    obj_fields = ["class", "view", "bbox", "bndbox", "orglabel", "truncated", "occluded",
                  "difficult", "viewpoint", "cad_index", "polygon", "mask"]
    objs = np.zeros((1, 3), dtype=[(f, "O") for f in obj_fields])
    rows = [
        ("car", [10.5, 20.0, 300.0, 200.25], 0, 1, 0,
         viewpoint(266.5, -4.68, 270.0, 0.0, -0.0178, 5.8951, 256.699, 165.546), 9),
        ("car", [1.0, 2.0, 3.0, 4.0], 1, 0, 1,
         viewpoint(None, None, 45.0, 15.0, 10.0, 0.0, 100.0, 50.0), 3),
        ("person", [5.0, 6.0, 7.0, 8.0], 0, 0, 0, None, 0),
    ]
    for k, (cls, bbox, tr, oc, di, vp, cad) in enumerate(rows):
        o = objs[0, k]
        o["class"] = np.array([cls])
        o["view"] = np.array(["Frontal"])
        o["bbox"] = np.array([bbox])
        o["bndbox"] = np.zeros((0, 0))
        o["orglabel"] = np.zeros((0, 0))
        o["truncated"] = np.array([[float(tr)]])
        o["occluded"] = np.array([[float(oc)]])
        o["difficult"] = np.array([[float(di)]])
        o["viewpoint"] = np.zeros((0, 0)) if vp is None else vp
        o["cad_index"] = np.array([[float(cad)]])
        o["polygon"] = np.zeros((0, 0))
        o["mask"] = np.zeros((0, 0))
    record = {"filename": np.array(["n02958343_2202.JPEG"]), "folder": np.array(["car_imagenet"]),
              "source": {"database": np.array(["ImageNet"])},
              "imgsize": np.array([[500.0, 334.0, 3.0]]), "database": np.array(["ImageNet"]),
              "objects": objs}
    scipy.io.savemat(sys.argv[1], {"record": record})
    print("wrote", sys.argv[1])


if __name__ == "__main__":
    main()
