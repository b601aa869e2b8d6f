#!/usr/bin/env bash
# --backbone dinov2: end to end on a seeded random checkpoint in the official layout
# (tests/oracles/torch_dinov2.py, D = 128, 2 heads: the default D / 64): `dinemo features` against
# the PyTorch module, .pth and .safetensors alike, intermediate blocks, an image that is not a
# multiple of 14, then train and estimate with the identity recorded, and the errors.
set -euo pipefail
dinemo="$1"; work="$2"; src="$3"
rm -rf "$work"; mkdir -p "$work"; cd "$work"
py=/usr/bin/python3
fail() { echo "cli_dinov2: FAIL: $*" >&2; exit 1; }
if ! $py -c 'import torch' 2> /dev/null; then
  echo "*** SKIPPED: $py cannot import torch (python3-torch); the dinov2 CLI test did not run ***"
  exit 0
fi
$py "$src/tests/oracles/torch_dinov2.py" ck --embed-dim 128 --depth 2 --heads 2 --seed 3 --size 56x84 > /dev/null
# The oracle's image as PNG (written by hand: no imaging module is needed).
$py - <<'PY'
import numpy as np, struct, zlib
img = np.fromfile("ck/image_56x84.u8", dtype=np.uint8).reshape(56, 84, 3)
def png(path, a):
    h, w, _ = a.shape
    raw = b"".join(b"\x00" + a[r].tobytes() for r in range(h))
    def chunk(t, d): return struct.pack(">I", len(d)) + t + d + struct.pack(">I", zlib.crc32(t + d))
    with open(path, "wb") as f:
        f.write(b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
                + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
png("img.png", img)
big = np.zeros((60, 90, 3), np.uint8); big[:56, :84] = img  # 4 more rows, 6 more columns
png("big.png", big)
PY
"$dinemo" features --backbone dinov2:ck/model.pth --image img.png --out f.npy > features.txt \
  || fail "features: $(cat features.txt)"
grep -q "f.npy: 4 x 6 x 128 (stride 14) from 56 x 84, backbone dinov2:model@[0-9a-f]\{16\}:input=multiple:stride=14:dim=128:embed=128:depth=2:heads=2:registers=0:blocks=1:norm=1" features.txt \
  || fail "features report: $(cat features.txt)"
"$dinemo" features --backbone dinov2:ck/model.safetensors --image img.png --out s.npy > /dev/null || fail "safetensors"
"$dinemo" features --backbone dinov2:ck/model.pth:0,-1 --image img.png --out b.npy --backbone-threads 2 > /dev/null \
  || fail "blocks 0,-1"
"$dinemo" features --backbone dinov2:ck/model.pth --image big.png --out g.npy > /dev/null || fail "60 x 90 image"
# --backbone-threads 0 is every core, as --threads is everywhere.
"$dinemo" features --backbone dinov2:ck/model.pth --image img.png --out t0.npy --backbone-threads 0 > /dev/null \
  || fail "--backbone-threads 0"
$py - <<'PY' || fail "features differ from PyTorch"
import numpy as np
def unit(a): return a / np.linalg.norm(a, axis=-1, keepdims=True)
ref = [unit(np.fromfile(f"ck/torch_56x84_block{i}.f32", dtype="<f4").reshape(4, 6, 128)) for i in (0, 1)]
f = np.load("f.npy")
assert f.shape == (4, 6, 128) and f.dtype == np.float32, (f.shape, f.dtype)
err = np.abs(f - ref[1]).max()
assert err <= 1e-4, err
assert np.array_equal(np.load("s.npy"), f)
b = np.load("b.npy")
assert b.shape == (4, 6, 256), b.shape
assert np.abs(b - np.concatenate([ref[0], ref[1]], axis=-1) / np.sqrt(2)).max() <= 1e-4  # each part unit, then the pixel
assert np.array_equal(np.load("g.npy"), f)  # the 4 extra rows and 6 columns are dropped
assert np.abs(np.load("t0.npy") - f).max() <= 1e-6  # threads split rows, not sums
print(f"dinov2 features vs torch: max |error| {err:.2e}")
PY
# dinemo pca fits 16 of the two blocks' 256 directions on two images; --backbone-pca applies them,
# and the identity records the projection.
"$dinemo" pca --backbone dinov2:ck/model.pth:0,-1 --image img.png --image big.png --dim 16 --out pca.safetensors \
  > pca.txt || fail "pca: $(cat pca.txt)"
grep -q "pca.safetensors: 256 -> 16 dimensions from 48 pixels of 2 images" pca.txt || fail "pca report: $(cat pca.txt)"
"$dinemo" features --backbone dinov2:ck/model.pth:0,-1 --backbone-pca pca.safetensors --image img.png --out p.npy \
  > pf.txt || fail "features --backbone-pca: $(cat pf.txt)"
grep -q "p.npy: 4 x 6 x 16 (stride 14) .*:blocks=0,1:norm=1:pca=16@[0-9a-f]\{16\}" pf.txt || fail "pca identity: $(cat pf.txt)"
$py - <<'PY' || fail "--backbone-pca differs from numpy's projection"
import json, struct
import numpy as np
raw = open("pca.safetensors", "rb").read()
n = struct.unpack("<Q", raw[:8])[0]
head = json.loads(raw[8:8 + n])
def tensor(name):
    t = head[name]; a, b = t["data_offsets"]
    return np.frombuffer(raw[8 + n + a:8 + n + b], dtype={"F32": "<f4", "U8": "u1"}[t["dtype"]]).reshape(t["shape"])
b = np.load("b.npy").reshape(-1, 256)
y = (b - tensor("mean")) @ tensor("basis")
y /= np.linalg.norm(y, axis=1, keepdims=True)
p = np.load("p.npy").reshape(-1, 16)
assert np.abs(p - y).max() <= 1e-5, np.abs(p - y).max()
assert bytes(tensor("backbone")).decode().startswith("dinov2:model@")
var = tensor("variance")
assert np.all(np.diff(var) <= 0) and var[-1] >= 0, var
PY
refused() {  # refused WHAT PATTERN CMD...: CMD must fail with PATTERN on stderr
  local what="$1" pattern="$2"; shift 2
  if "$@" > out.txt 2> err.txt; then fail "$what was accepted"; fi
  grep -q -- "$pattern" err.txt || fail "$what: $(cat err.txt)"
}
refused "a PCA of other blocks" "fitted on the features of" \
  "$dinemo" features --backbone dinov2:ck/model.pth --backbone-pca pca.safetensors --image img.png --out q.npy
refused "a PCA with classical features" "only dinov2: backbones take a PCA" \
  "$dinemo" features --backbone classical --backbone-pca pca.safetensors --image img.png --out q.npy
refused "more directions than dimensions" "the backbone gives 256" \
  "$dinemo" pca --backbone dinov2:ck/model.pth:0,-1 --image img.png --dim 300 --out q.safetensors
refused "a PCA file that is not one" "no tensor 'mean'" \
  "$dinemo" features --backbone dinov2:ck/model.pth --backbone-pca ck/model.safetensors --image img.png --out q.npy

# Train and estimate with the native ViT; its identity is recorded and enforced.
"$dinemo" synth-chairs --out small --count 4 --seed 5 --height 56 --width 56 --focal 262 --pairs 0 > /dev/null
"$dinemo" train --dataset small --reference small/reference_chair_0.glb --backbone dinov2:ck/model.pth --out model \
  --epochs 1 --batch 2 > train.txt 2>&1 || fail "train: $(cat train.txt)"
grep -q '"backbone": "dinov2:model@[0-9a-f]\{16\}:input=multiple:stride=14:dim=128:' model/train.json \
  || fail "train.json identity: $(cat model/train.json)"
"$dinemo" estimate --dataset small --mesh model/neural_mesh.glb --backbone dinov2:ck/model.safetensors --out p.jsonl \
  > /dev/null || fail "estimate with the same weights as .safetensors"
[ "$(wc -l < p.jsonl)" -eq 4 ] || fail "4 predictions expected: $(cat p.jsonl)"
if "$dinemo" estimate --dataset small --mesh model/neural_mesh.glb --out q.jsonl 2> err.txt; then
  fail "classical features accepted for a DINOv2 mesh"
fi
grep -q "trained on backbone 'dinov2:model@" err.txt || fail "mismatch message: $(cat err.txt)"
# Errors: one clear line naming the file or tensor, nothing written.
if "$dinemo" features --backbone dinov2:none.pth --image img.png --out x.npy 2> err.txt; then fail "missing file"; fi
grep -q "none.pth is not a file" err.txt || fail "missing file message: $(cat err.txt)"
printf 'not a zip' > bad.pth
if "$dinemo" features --backbone dinov2:bad.pth --image img.png --out x.npy 2> err.txt; then fail "bad checkpoint"; fi
grep -q "bad.pth: not a torch.save zip file" err.txt || fail "bad checkpoint message: $(cat err.txt)"
if "$dinemo" features --backbone dinov2:ck/model.pth:5 --image img.png --out x.npy 2> err.txt; then fail "block 5"; fi
grep -q "blocks holds 5, outside \[-2, 2)" err.txt || fail "block message: $(cat err.txt)"
[ ! -e x.npy ] || fail "x.npy written by a failed run"
echo "cli_dinov2: all checks passed"
