#!/usr/bin/env python3
"""Export a DINOv2 ViT backbone to ONNX files that OpenCV 4.6 DNN runs correctly.

Run with the Debian python (`/usr/bin/python3`; needs python3-torch and python3-onnx).

The model is the official DINOv2 architecture (facebookresearch/dinov2): patch 14, LayerScale,
LayerNorm eps 1e-6, exact (erf) GELU, attention scale head_dim^-0.5, and the positional table resized
exactly as the official `interpolate_pos_encoding` does (bicubic, antialias off, scale factor
(h0 + 0.1) / M for plain models; size=(h0, w0), antialias on, for register models). Weights come from a
checkpoint in the official layout (`--checkpoint dinov2_vits14.pth`) or are seeded random.

OpenCV 4.6 cannot execute the graph torch.onnx.export makes of that module (see docs/backbones.md), so
the exported graph is a rewrite of the same function:
  * batch fixed to 1, tokens as 2-D [N, C] matrices (OpenCV cannot broadcast [1, N, C] * [C]);
  * the class token and the resized positional table are constants computed here in PyTorch and baked
    into each per-resolution file (no Expand, no cubic Resize in the graph);
  * LayerNorm written out (mean/var in 3-D with keepdim, affine in 2-D; no LayerNormalization op);
  * the attention scale folded into the q rows of qkv (MatMul(act, act) followed by Mul(scalar) is
    silently miscomputed by OpenCV 4.6's fusion);
  * every initializer materialised (no Identity-on-constant de-duplication).
One file per input resolution, output = final-norm patch tokens as (1, C, H/14, W/14).

`--standard` also writes the plain torch.onnx.export of the official module (opset 17: LayerNormalization,
Expand, cubic Resize) for onnxruntime, to show that the rewrite computes the same function.
`--reference` writes a seeded random uint8 image, its normalised input blob, and the PyTorch output of the
official module, so tests can compare every runtime against PyTorch.

Examples:
  /usr/bin/python3 scripts/export_dinov2_onnx.py --out-dir models --size 224 --size 448
  /usr/bin/python3 scripts/export_dinov2_onnx.py --checkpoint dinov2_vits14_pretrain.pth --size 448x672
  /usr/bin/python3 scripts/export_dinov2_onnx.py --embed-dim 64 --depth 2 --heads 2 --size 56 --standard \\
      --reference --out-dir /some/scratch
"""
from __future__ import annotations

import argparse
import json
import math
import os
import sys
import tempfile
import warnings

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

PATCH = 14
ARCHS = {  # name: (embed_dim, depth, heads)
    "vits14": (384, 12, 6),
    "vitb14": (768, 12, 12),
    "vitl14": (1024, 24, 16),
}
# ImageNet statistics, as DINOv2's transforms use them (RGB order, on [0, 1] pixels).
MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)


# ------------------------------------------------------------------------------------------------
# The official architecture (module names match the official checkpoint keys).
# ------------------------------------------------------------------------------------------------
class PatchEmbed(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.proj = nn.Conv2d(3, dim, kernel_size=PATCH, stride=PATCH)

    def forward(self, x):  # (B, 3, H, W) -> (B, N, C)
        return self.proj(x).flatten(2).transpose(1, 2)


class Attention(nn.Module):
    def __init__(self, dim: int, heads: int):
        super().__init__()
        self.num_heads = heads
        self.scale = (dim // heads) ** -0.5
        self.qkv = nn.Linear(dim, dim * 3, bias=True)
        self.proj = nn.Linear(dim, dim, bias=True)

    def forward(self, x):
        B, N, C = x.shape
        qkv = self.qkv(x).reshape(B, N, 3, self.num_heads, C // self.num_heads).permute(2, 0, 3, 1, 4)
        q, k, v = qkv[0] * self.scale, qkv[1], qkv[2]
        attn = (q @ k.transpose(-2, -1)).softmax(dim=-1)
        x = (attn @ v).transpose(1, 2).reshape(B, N, C)
        return self.proj(x)


class LayerScale(nn.Module):
    def __init__(self, dim: int, init: float = 1e-5):
        super().__init__()
        self.gamma = nn.Parameter(init * torch.ones(dim))

    def forward(self, x):
        return x * self.gamma


class Mlp(nn.Module):
    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.fc1 = nn.Linear(dim, hidden)
        self.act = nn.GELU()  # exact (erf)
        self.fc2 = nn.Linear(hidden, dim)

    def forward(self, x):
        return self.fc2(self.act(self.fc1(x)))


class SwiGLUFFN(nn.Module):
    """ViT-g's FFN (official SwiGLUFFN / SwiGLUFFNFused in eval): w3(silu(x1) * x2), where
    x1, x2 are the two halves of w12(x)."""

    def __init__(self, dim: int, hidden: int):
        super().__init__()
        self.w12 = nn.Linear(dim, 2 * hidden)
        self.w3 = nn.Linear(hidden, dim)

    def forward(self, x):
        x1, x2 = self.w12(x).chunk(2, dim=-1)
        return self.w3(F.silu(x1) * x2)


def swiglu_hidden(dim: int) -> int:
    """The official SwiGLUFFNFused width for mlp_ratio 4: 2/3 of 4·dim, rounded up to 8."""
    return (int(4 * dim * 2 / 3) + 7) // 8 * 8


class Block(nn.Module):
    def __init__(self, dim: int, heads: int, ffn: str = "mlp", hidden: int | None = None):
        super().__init__()
        self.norm1 = nn.LayerNorm(dim, eps=1e-6)
        self.attn = Attention(dim, heads)
        self.ls1 = LayerScale(dim)
        self.norm2 = nn.LayerNorm(dim, eps=1e-6)
        if ffn == "swiglu":
            self.mlp = SwiGLUFFN(dim, hidden or swiglu_hidden(dim))
        else:
            self.mlp = Mlp(dim, hidden or 4 * dim)
        self.ls2 = LayerScale(dim)

    def forward(self, x):
        x = x + self.ls1(self.attn(self.norm1(x)))
        return x + self.ls2(self.mlp(self.norm2(x)))


class DinoVisionTransformer(nn.Module):
    """DINOv2's DinoVisionTransformer (eval mode, flat blocks; the mlp FFN, or ViT-g's SwiGLU)."""

    def __init__(self, dim: int, depth: int, heads: int, pos_patches: int = 37, registers: int = 0,
                 ffn: str = "mlp", hidden: int | None = None):
        super().__init__()
        self.embed_dim, self.num_heads, self.num_register_tokens = dim, heads, registers
        self.patch_embed = PatchEmbed(dim)
        self.cls_token = nn.Parameter(torch.zeros(1, 1, dim))
        self.pos_embed = nn.Parameter(torch.zeros(1, 1 + pos_patches * pos_patches, dim))
        self.register_tokens = nn.Parameter(torch.zeros(1, registers, dim)) if registers else None
        self.mask_token = nn.Parameter(torch.zeros(1, dim))
        self.ffn = ffn
        self.blocks = nn.ModuleList([Block(dim, heads, ffn, hidden) for _ in range(depth)])
        self.norm = nn.LayerNorm(dim, eps=1e-6)
        # Register models resize without the +0.1 kludge and with antialiasing (official defaults).
        self.interpolate_offset = 0.0 if registers else 0.1
        self.interpolate_antialias = bool(registers)

    def interpolate_pos_encoding(self, x, w, h):
        """Official code, verbatim in substance. Note `w` is the height here (official naming)."""
        npatch = x.shape[1] - 1
        N = self.pos_embed.shape[1] - 1
        if npatch == N and w == h:
            return self.pos_embed
        pos_embed = self.pos_embed.float()
        class_pos_embed = pos_embed[:, 0]
        patch_pos_embed = pos_embed[:, 1:]
        dim = x.shape[-1]
        w0, h0 = w // PATCH, h // PATCH
        M = int(math.sqrt(N))
        assert N == M * M
        kwargs = {}
        if self.interpolate_offset:
            kwargs["scale_factor"] = (float(w0 + self.interpolate_offset) / M,
                                      float(h0 + self.interpolate_offset) / M)
        else:
            kwargs["size"] = (w0, h0)
        patch_pos_embed = F.interpolate(patch_pos_embed.reshape(1, M, M, dim).permute(0, 3, 1, 2),
                                        mode="bicubic", antialias=self.interpolate_antialias, **kwargs)
        assert (w0, h0) == patch_pos_embed.shape[-2:]
        patch_pos_embed = patch_pos_embed.permute(0, 2, 3, 1).view(1, -1, dim)
        return torch.cat((class_pos_embed.unsqueeze(0), patch_pos_embed), dim=1)

    def prepare_tokens(self, x):
        B, _, w, h = x.shape
        x = self.patch_embed(x)
        x = torch.cat((self.cls_token.expand(x.shape[0], -1, -1), x), dim=1)
        x = x + self.interpolate_pos_encoding(x, w, h)
        if self.register_tokens is not None:
            x = torch.cat((x[:, :1], self.register_tokens.expand(x.shape[0], -1, -1), x[:, 1:]), dim=1)
        return x

    def forward(self, x):
        """(B, 3, H, W) -> final-norm patch features (B, C, H/14, W/14)."""
        B, _, H, W = x.shape
        t = self.prepare_tokens(x)
        for blk in self.blocks:
            t = blk(t)
        t = self.norm(t)[:, 1 + self.num_register_tokens:]
        return t.reshape(B, H // PATCH, W // PATCH, -1).permute(0, 3, 1, 2)


def random_init(model: DinoVisionTransformer, seed: int) -> None:
    """Seeded weights with the spread of a trained model (LayerScale ~0.1-1 so blocks matter, and
    non-trivial LayerNorm affines so no two initializers are identical)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for name, p in model.named_parameters():
            if name.endswith("gamma"):
                p.copy_(0.1 + 0.9 * torch.rand(p.shape, generator=g))
            elif "norm" in name and name.endswith("weight"):
                p.copy_(1.0 + 0.2 * torch.randn(p.shape, generator=g))
            elif p.dim() >= 2 and name != "pos_embed" and "token" not in name:
                fan_in = p[0].numel()
                p.copy_(torch.randn(p.shape, generator=g) / math.sqrt(fan_in))
            else:
                p.copy_(0.2 * torch.randn(p.shape, generator=g))


def load_checkpoint(path: str, registers: int, heads_override: int | None = None):
    sd = torch.load(path, map_location="cpu")
    for key in ("model", "teacher", "state_dict"):
        if isinstance(sd, dict) and key in sd and isinstance(sd[key], dict):
            sd = sd[key]
    sd = {k.removeprefix("backbone."): v for k, v in sd.items()}
    try:
        dim = sd["cls_token"].shape[-1]
        depth = 1 + max(int(k.split(".")[1]) for k in sd if k.startswith("blocks."))
        pos = int(round(math.sqrt(sd["pos_embed"].shape[1] - 1)))
    except KeyError as e:
        sys.exit(f"{path}: not an official DINOv2 state dict (missing {e})")
    if "blocks.0.attn.qkv.weight" not in sd:
        sys.exit(f"{path}: chunked/ other block layout not supported (need blocks.<i>.attn.qkv.weight)")
    heads = heads_override or {384: 6, 768: 12, 1024: 16, 1536: 24}.get(dim)
    if heads is None:
        sys.exit(f"{path}: embed dim {dim} is not ViT-S/B/L/g; give --heads")
    regs = sd["register_tokens"].shape[1] if "register_tokens" in sd else 0
    swiglu = "blocks.0.mlp.w12.weight" in sd
    hidden = sd["blocks.0.mlp.w12.weight"].shape[0] // 2 if swiglu else sd["blocks.0.mlp.fc1.weight"].shape[0]
    model = DinoVisionTransformer(dim, depth, heads, pos, regs or registers, "swiglu" if swiglu else "mlp", hidden)
    missing, unexpected = model.load_state_dict(sd, strict=False)
    if missing or unexpected:
        sys.exit(f"{path}: state dict mismatch: missing {missing}, unexpected {unexpected}")
    return model


# ------------------------------------------------------------------------------------------------
# The OpenCV-4.6-friendly rewrite of the same function, for one fixed input size.
# ------------------------------------------------------------------------------------------------
class OpenCvDinoV2(nn.Module):
    def __init__(self, ref: DinoVisionTransformer, height: int, width: int):
        super().__init__()
        if ref.ffn != "mlp":
            sys.exit("the OpenCV rewrite covers the mlp FFN only, not ViT-g's SwiGLU: export the official "
                     "module (--standard) or run the checkpoint natively (--backbone dinov2:FILE.pth)")
        self.h0, self.w0 = height // PATCH, width // PATCH
        self.dim, self.heads = ref.embed_dim, ref.num_heads
        self.regs = ref.num_register_tokens
        self.patch = nn.Conv2d(3, self.dim, PATCH, PATCH)
        self.patch.load_state_dict(ref.patch_embed.proj.state_dict())
        with torch.no_grad():
            # Positional table resized by the official code, in PyTorch, baked for this resolution.
            probe = torch.zeros(1, 1 + self.h0 * self.w0, self.dim)
            pos = ref.interpolate_pos_encoding(probe, height, width)[0]  # (1 + hw, C)
            lead = [ref.cls_token[0, 0] + pos[0]]
            if self.regs:
                lead += list(ref.register_tokens[0])
            self.register_buffer("lead", torch.stack(lead).clone())  # (1 + R, C)
            self.register_buffer("pos_patch", pos[1:].clone())        # (hw, C)
        hd = self.dim // self.heads
        self.blocks = []
        for i, blk in enumerate(ref.blocks):
            p = {}
            with torch.no_grad():
                wqkv = blk.attn.qkv.weight.clone()  # (3C, C), rows = [q; k; v]
                bqkv = blk.attn.qkv.bias.clone()
                wqkv[: self.dim] *= hd ** -0.5       # fold the attention scale into q
                bqkv[: self.dim] *= hd ** -0.5
                p["n1w"], p["n1b"] = blk.norm1.weight, blk.norm1.bias
                p["wqkv"], p["bqkv"] = wqkv.t(), bqkv
                p["wproj"], p["bproj"] = blk.attn.proj.weight.t(), blk.attn.proj.bias
                p["ls1"], p["ls2"] = blk.ls1.gamma, blk.ls2.gamma
                p["n2w"], p["n2b"] = blk.norm2.weight, blk.norm2.bias
                p["w1"], p["b1"] = blk.mlp.fc1.weight.t(), blk.mlp.fc1.bias
                p["w2"], p["b2"] = blk.mlp.fc2.weight.t(), blk.mlp.fc2.bias
            names = {}
            for k, v in p.items():
                n = f"b{i}_{k}"
                self.register_buffer(n, v.detach().contiguous().clone())
                names[k] = n
            self.blocks.append(names)
        with torch.no_grad():
            self.register_buffer("nw", ref.norm.weight.detach().clone())
            self.register_buffer("nb", ref.norm.bias.detach().clone())

    def _ln(self, x, w, b):
        # Statistics in 3-D (OpenCV 4.6 cannot row-broadcast a 2-D activation), affine in 2-D.
        n = x.shape[0]
        x3 = x.reshape(1, n, self.dim)
        mu = x3.mean(dim=-1, keepdim=True)
        d = x3 - mu
        var = (d * d).mean(dim=-1, keepdim=True)
        y = d / torch.sqrt(var + 1e-6)
        return y.reshape(n, self.dim) * w + b

    def forward(self, img):  # (1, 3, H, W) -> (1, C, H/14, W/14)
        C, hd, nh = self.dim, self.dim // self.heads, self.heads
        hw = self.h0 * self.w0
        x = self.patch(img).reshape(C, hw).transpose(0, 1) + self.pos_patch  # (hw, C)
        x = torch.cat([self.lead, x], dim=0)                                  # (N, C)
        n = x.shape[0]
        for names in self.blocks:
            g = lambda k: getattr(self, names[k])  # noqa: E731
            y = self._ln(x, g("n1w"), g("n1b"))
            qkv = y @ g("wqkv") + g("bqkv")                                    # (N, 3C)
            q = qkv[:, :C].reshape(n, nh, hd).transpose(0, 1)                  # (h, N, hd)
            k = qkv[:, C:2 * C].reshape(n, nh, hd).permute(1, 2, 0)            # (h, hd, N)
            v = qkv[:, 2 * C:].reshape(n, nh, hd).transpose(0, 1)              # (h, N, hd)
            a = torch.softmax(q @ k, dim=-1)                                   # (h, N, N)
            o = (a @ v).transpose(0, 1).reshape(n, C)
            x = x + (o @ g("wproj") + g("bproj")) * g("ls1")
            y = self._ln(x, g("n2w"), g("n2b"))
            y = y @ g("w1") + g("b1")
            y = 0.5 * y * (1.0 + torch.erf(y * (1.0 / math.sqrt(2.0))))          # exact GELU
            x = x + (y @ g("w2") + g("b2")) * g("ls2")
        x = self._ln(x, self.nw, self.nb)[1 + self.regs:]                       # (hw, C)
        return x.transpose(0, 1).reshape(1, C, self.h0, self.w0)


# ------------------------------------------------------------------------------------------------
def atomic_write(path: str, write) -> None:
    d = os.path.dirname(os.path.abspath(path))
    os.makedirs(d, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=d, prefix=".tmp-", suffix=os.path.basename(path))
    os.close(fd)
    os.chmod(tmp, 0o644)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_npy(path: str, array: np.ndarray) -> None:
    def write(p):
        with open(p, "wb") as f:
            np.save(f, array)
    atomic_write(path, write)


def write_sidecar(onnx_path: str, h: int, w: int) -> None:
    """<file>.onnx.json: the preprocessing `dinemo --backbone onnx:<file>.onnx` reads
    (docs/backbones.md): the baked input size, patch stride 14, ImageNet mean/std on [0, 1] RGB."""
    doc = {"input": [h, w], "stride": 14, "scale": 1.0 / 255.0, "mean": [0.485, 0.456, 0.406],
           "std": [0.229, 0.224, 0.225], "channels": "RGB"}

    def write(p):
        with open(p, "w") as f:
            json.dump(doc, f, indent=1)
            f.write("\n")
    atomic_write(onnx_path + ".json", write)


def export(module: nn.Module, x: torch.Tensor, path: str, opset: int) -> None:
    import onnx
    with torch.no_grad():
        atomic_write(path, lambda p: torch.onnx.export(
            module, (x,), p, opset_version=opset, input_names=["image"], output_names=["features"],
            do_constant_folding=True))
    onnx.checker.check_model(onnx.load(path))


def check_opencv_ops(path: str) -> None:
    """Fails if the rewrite contains an op OpenCV 4.6 is known to mis-handle."""
    import onnx
    m = onnx.load(path)
    bad = {"LayerNormalization", "Expand", "Identity", "Pow", "Resize", "Gather"}
    ops = {n.op_type for n in m.graph.node}
    if ops & bad:
        sys.exit(f"{path}: rewrite contains ops OpenCV 4.6 cannot run: {sorted(ops & bad)}")


def parse_size(s: str):
    parts = s.lower().split("x")
    h, w = (int(parts[0]), int(parts[-1]))
    if h <= 0 or w <= 0 or h % PATCH or w % PATCH:
        raise argparse.ArgumentTypeError(f"--size {s}: height and width must be positive multiples of {PATCH}")
    return h, w


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out-dir", default=".", help="folder for the .onnx (and reference .npy) files")
    ap.add_argument("--name", default=None, help="file name prefix (default: the architecture)")
    ap.add_argument("--size", type=parse_size, action="append",
                    help="input HxW (or one number for square), multiple of 14; repeatable (default 224)")
    ap.add_argument("--arch", choices=sorted(ARCHS), default="vits14")
    ap.add_argument("--embed-dim", type=int, help="override the architecture's width")
    ap.add_argument("--depth", type=int, help="override the number of blocks")
    ap.add_argument("--heads", type=int, help="override the number of heads (also for checkpoints)")
    ap.add_argument("--registers", type=int, default=0, help="register tokens (random weights only)")
    ap.add_argument("--pos-patches", type=int, default=37, help="positional table side (random weights)")
    ap.add_argument("--checkpoint", help="official DINOv2 state dict (.pth); else seeded random weights")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--opset", type=int, default=14, help="opset of the OpenCV files (11..17)")
    ap.add_argument("--standard", action="store_true",
                    help="also write <name>_<HxW>_standard.onnx, the plain export (opset 17) for onnxruntime")
    ap.add_argument("--reference", action="store_true",
                    help="also write <name>_<HxW>_image.npy (uint8 HxWx3), _input.npy (1x3xHxW) and "
                         "_torch.npy (the PyTorch output)")
    ap.add_argument("--threads", type=int, default=2)
    args = ap.parse_args(argv)
    torch.set_num_threads(args.threads)
    # The official module's shape arithmetic is constant per file by design; silence the tracer.
    warnings.filterwarnings("ignore", category=torch.jit.TracerWarning)
    warnings.filterwarnings("ignore", message="The shape inference of prim::Constant")
    sizes = args.size or [(224, 224)]

    if args.checkpoint:
        model = load_checkpoint(args.checkpoint, args.registers, args.heads)
    else:
        dim, depth, heads = ARCHS[args.arch]
        dim = args.embed_dim or dim
        depth = args.depth or depth
        heads = args.heads or heads
        if dim % heads:
            sys.exit(f"--embed-dim {dim} is not divisible by --heads {heads}")
        model = DinoVisionTransformer(dim, depth, heads, args.pos_patches, args.registers)
        random_init(model, args.seed)
    model.eval()
    name = args.name or args.arch

    for (h, w) in sizes:
        stem = os.path.join(args.out_dir, f"{name}_{h}x{w}")
        rng = np.random.default_rng(args.seed + 1000 * h + w)
        image = rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)
        x = (torch.from_numpy(image).float().permute(2, 0, 1)[None] / 255.0
             - torch.tensor(MEAN).view(1, 3, 1, 1)) / torch.tensor(STD).view(1, 3, 1, 1)
        x = x.contiguous()
        rewrite = OpenCvDinoV2(model, h, w).eval()
        with torch.no_grad():
            ref = model(x)
            err = (rewrite(x) - ref).abs().max().item()
        if err > 1e-4:
            sys.exit(f"{stem}: the rewrite differs from the official module by {err:.3g} in PyTorch")
        export(rewrite, x, stem + ".onnx", args.opset)
        check_opencv_ops(stem + ".onnx")
        write_sidecar(stem + ".onnx", h, w)
        msg = f"{stem}.onnx: out {tuple(ref.shape)}, rewrite vs official in torch {err:.2e}"
        if args.standard:
            export(model, x, stem + "_standard.onnx", 17)
            write_sidecar(stem + "_standard.onnx", h, w)
            msg += f"; {stem}_standard.onnx"
        if args.reference:
            save_npy(stem + "_image.npy", image)
            save_npy(stem + "_input.npy", x.numpy())
            save_npy(stem + "_torch.npy", ref.numpy())
        print(msg)
    return 0


if __name__ == "__main__":
    sys.exit(main())
