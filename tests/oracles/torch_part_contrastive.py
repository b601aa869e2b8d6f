#!/usr/bin/env python3
"""PyTorch-autograd oracle of dinemo::train::PartContrastiveLoss, AdamOptimizer and
MomentumBankUpdate (docs/method.md §4).

Usage: torch_part_contrastive.py DIR [DIR ...]
Each DIR holds the inputs written by tests/train/test_part_contrastive.cpp: meta.txt ("key value"
lines) and arrays as .f64 files (int64 ndim, int64 dims..., float64 values, little endian).
Writes out_terms.f64 [loss, ce, reg], out_grad_<name>.f64, out_adam_<name>.f64 (parameters
after `adam_steps` Adam steps of the full loss) and out_momentum_vertex.f64.
"""
import math
import os
import sys

import numpy as np
import torch
import torch.nn.functional as F

torch.set_num_threads(1)


def run(D):


    def read(name):
        with open(os.path.join(D, name + ".f64"), "rb") as f:
            nd = int(np.frombuffer(f.read(8), np.int64)[0])
            shape = tuple(int(s) for s in np.frombuffer(f.read(8 * nd), np.int64))
            return np.frombuffer(f.read(), np.float64).reshape(shape)


    def write(name, a):
        a = np.ascontiguousarray(np.asarray(a, dtype=np.float64))
        tmp = os.path.join(D, name + ".f64.tmp")
        with open(tmp, "wb") as f:
            f.write(np.array([a.ndim], np.int64).tobytes())
            f.write(np.array(a.shape, np.int64).tobytes())
            f.write(a.tobytes())
        os.replace(tmp, os.path.join(D, name + ".f64"))


    meta = {}
    with open(os.path.join(D, "meta.txt")) as f:
        for line in f:
            k, v = line.split()
            meta[k] = float(v)
    T, radius = meta["temperature"], meta["exclusion_radius_px"]
    log_scale, weight = meta["clutter_log_scale"], meta["clutter_weight"]
    has_head, S = int(meta["has_head"]), int(meta["num_samples"])

    init = {"vertex_bank": read("vertex_bank"), "background_bank": read("background_bank")}
    if has_head:
        init["head_weight"] = read("head_weight")
        init["head_bias"] = read("head_bias")

    samples = []
    for s in range(S):
        feats = torch.tensor(read(f"s{s}_features"))  # (h, w, D_in)
        stride = int(read(f"s{s}_stride")[0])
        xy = torch.tensor(read(f"s{s}_xy"))  # (N, 2)
        vis = read(f"s{s}_visible") > 0.5
        bg = read(f"s{s}_bg").astype(np.int64)
        h, w, din = feats.shape
        col, row = np.floor(xy[:, 0].numpy() / stride), np.floor(xy[:, 1].numpy() / stride)
        with np.errstate(invalid="ignore"):
            inside = vis & (col >= 0) & (row >= 0) & (col < w) & (row < h)
        idx = np.nonzero(inside)[0]
        pix = (row[idx] * w + col[idx]).astype(np.int64)
        flat = feats.reshape(h * w, din)
        samples.append((flat[pix], torch.tensor(idx), xy, flat[bg]))


    def loss_of(p):
        head = (lambda x: x @ p["head_weight"].T + p["head_bias"]) if has_head else (lambda x: x)
        mv = F.normalize(p["vertex_bank"], dim=1)
        mb = F.normalize(p["background_bank"], dim=1)
        mem = torch.cat([mv, mb], 0)
        n = mv.shape[0]
        logits, targets, bgf = [], [], []
        for x, idx, xy, xbg in samples:
            f = F.normalize(head(x), dim=1)
            lg = f @ mem.T / T
            lg = torch.cat([lg[:, :n], lg[:, n:] + log_scale], 1)
            d2 = ((xy[idx][:, None, :] - xy[None, :, :]) ** 2).sum(-1)  # NaN never <= r^2
            near = (d2 <= radius * radius) & (idx[:, None] != torch.arange(n)[None, :])
            lg = torch.cat([lg[:, :n].masked_fill(near, -math.inf), lg[:, n:]], 1)
            logits.append(lg)
            targets.append(idx)
            bgf.append(F.normalize(head(xbg), dim=1))
        ce = F.cross_entropy(torch.cat(logits), torch.cat(targets))
        reg = (torch.cat(bgf) @ mv.T).mean()
        return ce + weight * reg, ce, reg


    params = {k: torch.tensor(v, requires_grad=True) for k, v in init.items()}
    loss, ce, reg = loss_of(params)
    loss.backward()
    write("out_terms", [loss.item(), ce.item(), reg.item()])
    for k, v in params.items():
        write("out_grad_" + k, v.grad.numpy())

    # Adam on the full loss.
    params = {k: torch.tensor(v, requires_grad=True) for k, v in init.items()}
    opt = torch.optim.Adam(list(params.values()), lr=meta["adam_lr"],
                           betas=(meta["adam_beta1"], meta["adam_beta2"]), eps=meta["adam_eps"])
    for _ in range(int(meta["adam_steps"])):
        opt.zero_grad()
        loss_of(params)[0].backward()
        opt.step()
    for k, v in params.items():
        write("out_adam_" + k, v.detach().numpy())

    # NeMo momentum update of the vertex bank from the initial parameters.
    with torch.no_grad():
        p = {k: torch.tensor(v) for k, v in init.items()}
        head = (lambda x: x @ p["head_weight"].T + p["head_bias"]) if has_head else (lambda x: x)
        total = torch.zeros_like(p["vertex_bank"])
        for x, idx, _, _ in samples:
            total.index_add_(0, idx, F.normalize(head(x), dim=1))
        m = meta["momentum"]
        write("out_momentum_vertex",
              F.normalize(m * F.normalize(p["vertex_bank"], dim=1) + (1 - m) * total, dim=1).numpy())


for d in sys.argv[1:]:
    run(d)
