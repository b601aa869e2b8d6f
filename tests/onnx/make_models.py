#!/usr/bin/env python3
"""Test fixture: writes the small seeded ONNX models and PyTorch references the ONNX tests read.

  /usr/bin/python3 tests/onnx/make_models.py OUT_DIR

* tiny ViT (DINOv2 architecture, 2 blocks, dim 64, 2 heads) at 56x56 and 70x84, through
  scripts/export_dinov2_onnx.py: the OpenCV rewrite, the standard export, image/input/torch .npy,
  and the image as PNG (for the examples);
* seg_64x80.onnx: a seeded conv segmenter (1, 3, 64, 80) -> sigmoid (1, 1, 32, 40), + references;
* rank3_56x56.onnx: a net whose output is (1, C, N) tokens (the extractor must reject it);
* not_onnx.onnx: a text file.
Exits 77 (ctest: skipped) when torch or onnx is missing.
"""
import os
import sys

try:
    import numpy as np
    import onnx  # noqa: F401
    import torch
    import torch.nn as nn
except ImportError as e:  # pragma: no cover
    print(f"*** SKIPPED: {e} (install python3-torch python3-onnx) ***")
    sys.exit(77)

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "scripts"))
import export_dinov2_onnx as ex  # noqa: E402


class Segmenter(nn.Module):
    def __init__(self):
        super().__init__()
        self.c1 = nn.Conv2d(3, 8, 3, padding=1)
        self.c2 = nn.Conv2d(8, 1, 3, stride=2, padding=1)

    def forward(self, x):
        return torch.sigmoid(self.c2(torch.relu(self.c1(x))))


class Rank3(nn.Module):
    def __init__(self):
        super().__init__()
        self.proj = nn.Conv2d(3, 16, 14, 14)

    def forward(self, x):
        return self.proj(x).flatten(2)  # (1, 16, N): tokens, not a feature map


def save_png(path: str, image: np.ndarray) -> None:
    """8-bit RGB PNG with zlib only (the examples read images through dinemo::io)."""
    import struct
    import zlib

    def chunk(tag, data):
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    h, w, _ = image.shape
    raw = b"".join(b"\x00" + image[r].tobytes() for r in range(h))
    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b""))
    ex.atomic_write(path, lambda p: open(p, "wb").write(png))


def main() -> int:
    out = sys.argv[1]
    os.makedirs(out, exist_ok=True)
    torch.set_num_threads(2)
    torch.manual_seed(0)
    rc = ex.main(["--out-dir", out, "--name", "tiny", "--embed-dim", "64", "--depth", "2", "--heads", "2",
                  "--size", "56", "--size", "70x84", "--standard", "--reference", "--seed", "3"])
    if rc:
        return rc

    for stem in ("tiny_56x56", "tiny_70x84"):
        save_png(os.path.join(out, stem + "_image.png"), np.load(os.path.join(out, stem + "_image.npy")))

    seg = Segmenter().eval()
    with torch.no_grad():
        for p in seg.parameters():
            p.copy_(torch.randn(p.shape, generator=torch.Generator().manual_seed(p.numel())) * 0.5)
    rng = np.random.default_rng(7)
    image = rng.integers(0, 256, size=(64, 80, 3), dtype=np.uint8)
    # Segmenter preprocessing in the test: scale 1/255, mean 0.5, std 0.25, BGR order.
    x = (torch.from_numpy(image[:, :, ::-1].copy()).float().permute(2, 0, 1)[None] / 255.0 - 0.5) / 0.25
    with torch.no_grad():
        prob = seg(x)
    ex.export(seg, x, os.path.join(out, "seg_64x80.onnx"), 13)
    ex.save_npy(os.path.join(out, "seg_64x80_image.npy"), image)
    ex.save_npy(os.path.join(out, "seg_64x80_torch.npy"), prob.numpy())

    ex.export(Rank3().eval(), torch.zeros(1, 3, 56, 56), os.path.join(out, "rank3_56x56.onnx"), 13)
    ex.atomic_write(os.path.join(out, "not_onnx.onnx"),
                    lambda p: open(p, "w").write("this is a text file, not a protobuf ModelProto\n" * 4))
    print(f"models written to {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
