#!/usr/bin/env python3
"""Seeded DINOv2 checkpoints and the PyTorch outputs that tests/backbone/test_dinov2.cpp compares
the native forward with. The model is the official-architecture module of
scripts/export_dinov2_onnx.py (DinoVisionTransformer, random_init), unchanged.

Writes into OUT_DIR: model.pth (torch.save of the state dict), model.safetensors (the same
tensors, written by hand), and for each --size HxW: image_HxW.u8 (seeded uint8 H×W×3) and
torch_HxW_block<i>.f32, the final norm of block i's patch tokens as (H/14, W/14, D) float32, for
every block i (the last block's is the model's output).

Usage: /usr/bin/python3 tests/oracles/torch_dinov2.py OUT_DIR --embed-dim 64 --depth 2 --heads 2
           [--registers 4] [--pos-patches 37] [--seed 0] [--ffn swiglu] --size 224x224 --size 252x672
"""
import argparse
import json
import os
import struct
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scripts"))
import export_dinov2_onnx as ref  # noqa: E402


def write_safetensors(path, sd):
    header, blobs, at = {}, [], 0
    for name, t in sd.items():
        raw = t.detach().float().contiguous().numpy().astype("<f4").tobytes()
        header[name] = {"dtype": "F32", "shape": list(t.shape), "data_offsets": [at, at + len(raw)]}
        blobs.append(raw)
        at += len(raw)
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)) + text + b"".join(blobs))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    ap.add_argument("--embed-dim", type=int, default=64)
    ap.add_argument("--depth", type=int, default=2)
    ap.add_argument("--heads", type=int, default=2)
    ap.add_argument("--registers", type=int, default=0)
    ap.add_argument("--pos-patches", type=int, default=37)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--ffn", choices=["mlp", "swiglu"], default="mlp", help="swiglu: ViT-g's FFN")
    ap.add_argument("--hidden", type=int, default=None, help="FFN width (default: the official one)")
    ap.add_argument("--size", action="append", default=[])
    ap.add_argument("--no-outputs", action="store_true", help="only the checkpoints")
    ap.add_argument("--chunks", type=int, default=0,
                    help="also write model_chunked.pth: the blocks in this many chunks (blocks.<c>.<i>.*), "
                         "as DINOv2's training checkpoints with block_chunks > 0 hold them")
    a = ap.parse_args()
    torch.set_num_threads(1)
    os.makedirs(a.out, exist_ok=True)
    model = ref.DinoVisionTransformer(a.embed_dim, a.depth, a.heads, a.pos_patches, a.registers, a.ffn, a.hidden)
    ref.random_init(model, a.seed)
    model.eval()
    sd = model.state_dict()
    torch.save(sd, os.path.join(a.out, "model.pth"))
    write_safetensors(os.path.join(a.out, "model.safetensors"), sd)
    if a.chunks > 0:
        size = -(-a.depth // a.chunks)  # DINOv2's chunk size, depth / block_chunks
        chunked = {}
        for k, v in sd.items():
            if k.startswith("blocks."):
                i = int(k.split(".")[1])
                k = f"blocks.{i // size}.{k[len('blocks.'):]}"
            chunked[k] = v
        torch.save(chunked, os.path.join(a.out, "model_chunked.pth"))
    if a.no_outputs:
        return 0
    for s in a.size:
        h, w = (int(v) for v in s.split("x"))
        rng = np.random.default_rng(a.seed + 1000 * h + w)
        image = rng.integers(0, 256, size=(h, w, 3), dtype=np.uint8)
        image.tofile(os.path.join(a.out, f"image_{h}x{w}.u8"))
        x = (torch.from_numpy(image).float().permute(2, 0, 1)[None] / 255.0
             - torch.tensor(ref.MEAN).view(1, 3, 1, 1)) / torch.tensor(ref.STD).view(1, 3, 1, 1)
        with torch.no_grad():
            out = model(x.contiguous())[0].permute(1, 2, 0)  # (h0, w0, D)
            t = model.prepare_tokens(x.contiguous())
            for i, blk in enumerate(model.blocks):
                t = blk(t)
                tok = model.norm(t)[0, 1 + a.registers:].reshape(h // 14, w // 14, -1)
                if i == len(model.blocks) - 1:
                    assert torch.equal(tok, out)
                tok.numpy().astype("<f4").tofile(os.path.join(a.out, f"torch_{h}x{w}_block{i}.f32"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
