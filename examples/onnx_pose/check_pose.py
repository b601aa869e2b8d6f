#!/usr/bin/env python3
"""Checks example_onnx_pose's outputs: a JSON line with finite pose values and an overlay PNG of the
input image's size in which some pixels were drawn (the wireframe colour).

  check_pose.py STDOUT.txt OVERLAY.png INPUT.png
"""
import json
import math
import struct
import sys
import zlib


def png_rgb(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    pos, idat = 8, b""
    w = h = 0
    while pos < len(data):
        n, tag = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if tag == b"IHDR":
            w, h, depth, ctype = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and ctype == 2, f"{path}: expected 8-bit RGB, got depth {depth} type {ctype}"
        elif tag == b"IDAT":
            idat += body
        pos += 12 + n
    raw, rows, prev, i = zlib.decompress(idat), [], bytearray(3 * w), 0
    for _ in range(h):  # undo the PNG filters
        f, line = raw[i], bytearray(raw[i + 1:i + 1 + 3 * w])
        i += 1 + 3 * w
        for x in range(3 * w):
            a = line[x - 3] if x >= 3 else 0
            b, c = prev[x], prev[x - 3] if x >= 3 else 0
            if f == 1: line[x] = (line[x] + a) & 255
            elif f == 2: line[x] = (line[x] + b) & 255
            elif f == 3: line[x] = (line[x] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[x] = (line[x] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return w, h, rows


out = json.loads(open(sys.argv[1]).read().strip().splitlines()[-1])
for k in ("azimuth_deg", "elevation_deg", "theta_deg", "distance", "loss", "backbone_ms", "pose_ms"):
    if not math.isfinite(out[k]):
        sys.exit(f"{k} = {out[k]} is not finite")
w, h, rows = png_rgb(sys.argv[2])
w0, h0, rows0 = png_rgb(sys.argv[3])
if (w, h) != (w0, h0):
    sys.exit(f"overlay is {w}x{h}, input {w0}x{h0}")
changed = sum(1 for r in range(h) for x in range(w) if rows[r][3 * x:3 * x + 3] != rows0[r][3 * x:3 * x + 3])
drawn = sum(1 for r in range(h) for x in range(w) if rows[r][3 * x:3 * x + 3] == b"\x28\xff\x28")
print(f"pose {out}; overlay {w}x{h}, {changed} pixels changed, {drawn} in wireframe colour")
sys.exit(0 if drawn > 0 and changed == drawn else 1)
