#!/usr/bin/env python3
"""Checks of scripts/export_dinov2_onnx.py that need only PyTorch (ctest: onnx_export_script).

1. The module's state-dict keys are the official DINOv2 checkpoint layout (docs/method.md §7).
2. A checkpoint in that layout (also wrapped as {"teacher": ...} with a "backbone." prefix) round-trips:
   exporting from it gives the same PyTorch output as the seeded model it was saved from.
3. The baked positional table is the official bicubic resize with the +0.1 offset (scale factor), which
   differs from resizing to size=(h, w); register models use size=(h, w) with antialias.
4. The rewrite equals the official module for plain and register models at non-square sizes.
"""
import os
import sys
import tempfile

try:
    import numpy as np
    import torch
    import torch.nn.functional as F
except ImportError as e:  # pragma: no cover
    print(f"*** SKIPPED: {e} ***")
    sys.exit(77)

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
import export_dinov2_onnx as ex  # noqa: E402

torch.set_num_threads(2)
failures = []


def check(cond, msg):
    print(("ok   " if cond else "FAIL ") + msg)
    if not cond:
        failures.append(msg)


model = ex.DinoVisionTransformer(64, 2, 2, pos_patches=37)
ex.random_init(model, 3)
model.eval()
keys = set(model.state_dict())
official = {"cls_token", "pos_embed", "mask_token", "patch_embed.proj.weight", "patch_embed.proj.bias",
            "norm.weight", "norm.bias"}
for i in range(2):
    for k in ("norm1.weight", "norm1.bias", "attn.qkv.weight", "attn.qkv.bias", "attn.proj.weight",
              "attn.proj.bias", "ls1.gamma", "norm2.weight", "norm2.bias", "mlp.fc1.weight", "mlp.fc1.bias",
              "mlp.fc2.weight", "mlp.fc2.bias", "ls2.gamma"):
        official.add(f"blocks.{i}.{k}")
check(keys == official, f"state-dict keys are the official layout (extra {sorted(keys - official)}, "
                        f"missing {sorted(official - keys)})")

with tempfile.TemporaryDirectory() as d:
    ck = os.path.join(d, "ckpt.pth")
    torch.save({"teacher": {"backbone." + k: v for k, v in model.state_dict().items()}}, ck)
    loaded = ex.load_checkpoint(ck, 0, heads_override=2).eval()
    x = torch.randn(1, 3, 70, 84, generator=torch.Generator().manual_seed(1))
    with torch.no_grad():
        check(torch.equal(loaded(x), model(x)), "checkpoint round-trip gives the same function")
    rc = ex.main(["--checkpoint", ck, "--heads", "2", "--size", "70x84", "--out-dir", d, "--name", "ck",
                  "--reference"])
    check(rc == 0 and os.path.exists(os.path.join(d, "ck_70x84.onnx")), "export from a checkpoint")
    inp = torch.from_numpy(np.load(os.path.join(d, "ck_70x84_input.npy")))
    with torch.no_grad():
        check(np.array_equal(np.load(os.path.join(d, "ck_70x84_torch.npy")), model(inp).numpy()),
              "the reference output of the checkpoint export is the seeded model's")

# 3. positional table: 37x37 -> 5x6 patches.
rw = ex.OpenCvDinoV2(model, 70, 84)
table = model.pos_embed[0, 1:].reshape(1, 37, 37, 64).permute(0, 3, 1, 2)
with torch.no_grad():
    off = F.interpolate(table, scale_factor=(5.1 / 37, 6.1 / 37), mode="bicubic", antialias=False)
    size = F.interpolate(table, size=(5, 6), mode="bicubic", antialias=False)
baked = rw.pos_patch.reshape(5, 6, 64).permute(2, 0, 1)[None]
check(torch.allclose(baked, off, atol=1e-6), "baked table = bicubic with scale factor (h0+0.1)/M")
d_size = (baked - size).abs().max().item()
check(d_size > 1e-3, f"... and not the size=(h, w) resize (differs by {d_size:.3g})")
lead = model.cls_token[0, 0] + model.pos_embed[0, 0]
check(torch.allclose(rw.lead[0], lead), "class token row = cls_token + pos_embed[0]")

# 4. rewrite vs official, plain and register models.
for regs in (0, 4):
    m = ex.DinoVisionTransformer(64, 2, 4, pos_patches=16, registers=regs)
    ex.random_init(m, 9)
    m.eval()
    for (h, w) in ((56, 98), (84, 42)):
        x = torch.randn(1, 3, h, w, generator=torch.Generator().manual_seed(h + w))
        with torch.no_grad():
            err = (ex.OpenCvDinoV2(m, h, w)(x) - m(x)).abs().max().item()
        check(err < 1e-5, f"rewrite = official, registers={regs}, {h}x{w}: max err {err:.2e}")

if failures:
    print(f"{len(failures)} check(s) failed")
    sys.exit(1)
print("all export-script checks passed")
