"""Independent glTF 2.0 scene flattener (json + numpy only), the oracle of dinemo::io::ReadGltf.

usage: gltf_flatten.py MODEL.gltf OUT_VERTICES.npy OUT_FACES.npy
Walks the default scene (or scene 0) depth first in node order, composes node transforms
(matrix, else T * R * S with the quaternion (x, y, z, w)) and collects the TRIANGLES primitives'
POSITION (float VEC3) and indices. Buffers: relative .bin files or base64 data: URIs.
"""
import base64
import json
import os
import sys
import urllib.parse

import numpy as np

COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}
DTYPES = {5121: np.uint8, 5123: np.uint16, 5125: np.uint32, 5126: np.float32}


def load_buffers(doc, folder):
    out = []
    for b in doc["buffers"]:
        uri = b["uri"]
        if uri.startswith("data:"):
            out.append(base64.b64decode(uri.split(",", 1)[1]))
        else:
            with open(os.path.join(folder, urllib.parse.unquote(uri)), "rb") as f:
                out.append(f.read())
    return out


def accessor(doc, buffers, index):
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    dtype = np.dtype(DTYPES[acc["componentType"]])
    ncomp = COMPONENTS[acc["type"]]
    elem = dtype.itemsize * ncomp
    stride = view.get("byteStride", elem)
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    raw = buffers[view["buffer"]]
    rows = [np.frombuffer(raw, dtype=dtype, count=ncomp, offset=start + i * stride)
            for i in range(acc["count"])]
    return np.array(rows).reshape(acc["count"], ncomp)


def quat_to_matrix(x, y, z, w):
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def local_matrix(node):
    if "matrix" in node:
        return np.array(node["matrix"], dtype=np.float64).reshape(4, 4).T  # column-major
    t = np.eye(4)
    t[:3, 3] = node.get("translation", [0, 0, 0])
    r = np.eye(4)
    r[:3, :3] = quat_to_matrix(*node.get("rotation", [0, 0, 0, 1]))
    s = np.diag(list(node.get("scale", [1, 1, 1])) + [1.0])
    return t @ r @ s


def main():
    path, out_v, out_f = sys.argv[1:4]
    with open(path) as f:
        doc = json.load(f)
    buffers = load_buffers(doc, os.path.dirname(os.path.abspath(path)))
    verts, faces = [], []
    count = [0]

    def visit(n, parent):
        node = doc["nodes"][n]
        world = parent @ local_matrix(node)
        if "mesh" in node:
            for prim in doc["meshes"][node["mesh"]]["primitives"]:
                assert prim.get("mode", 4) == 4
                p = accessor(doc, buffers, prim["attributes"]["POSITION"]).astype(np.float64)
                homo = np.hstack([p, np.ones((len(p), 1))]) @ world.T
                if "indices" in prim:
                    idx = accessor(doc, buffers, prim["indices"]).reshape(-1).astype(np.int64)
                else:
                    idx = np.arange(len(p))
                verts.append(homo[:, :3])
                faces.append(idx.reshape(-1, 3) + count[0])
                count[0] += len(p)
        for c in node.get("children", []):
            visit(c, world)

    scene = doc["scenes"][doc.get("scene", 0)]
    for n in scene["nodes"]:
        visit(n, np.eye(4))
    np.save(out_v, np.vstack(verts))
    np.save(out_f, np.vstack(faces).astype(np.int32))
    print(f"{count[0]} vertices, {sum(len(f) for f in faces)} triangles")


if __name__ == "__main__":
    main()
