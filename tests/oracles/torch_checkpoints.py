#!/usr/bin/env python3
"""Writes the checkpoint files tests/backbone/test_checkpoint.cpp reads, with torch (seeded):

  sd.pth            torch.save of a state dict: float32, float16, bfloat16, a transposed view and
                    a slice sharing storages, a 0-d tensor, a Parameter, a nested module dict
  sd.safetensors    the same tensors (F32, F16, BF16 only), written by hand (the format is small)
  sd.pkl            sd.pth's pickle alone (the fuzz test mutates it and zips it again)
  expect/<name>.f32 every tensor as contiguous float32, and expect/manifest.txt: name dtype dims...
  legacy.pth        torch.save(..., _use_new_zipfile_serialization=False)
  evil_*.pth        zips whose pickle calls os.system / builtins.eval, or describes a tensor past its
                    storage, an absurd shape or storage, or a storage shorter than it says

Usage: /usr/bin/python3 tests/oracles/torch_checkpoints.py OUT_DIR
"""
import collections
import io
import json
import os
import pickle
import struct
import sys
import zipfile

import numpy as np
import torch


def write_zip(path, pkl, storages):
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        z.writestr("archive/data.pkl", pkl)
        for key, data in storages.items():
            z.writestr(f"archive/data/{key}", data)
        z.writestr("archive/version", "3\n")


class _Storage:
    def __init__(self, numel, key="0"):
        self.numel, self.key = numel, key


class _Tensor:
    def __init__(self, storage, offset, size, stride):
        self.args = (storage, offset, size, stride)

    def __reduce__(self):
        s, o, size, stride = self.args
        return (torch._utils._rebuild_tensor_v2, (s, o, size, stride, False, collections.OrderedDict()))


class _Pickler(pickle.Pickler):
    def persistent_id(self, obj):
        if isinstance(obj, _Storage):
            return ("storage", torch.FloatStorage, obj.key, "cpu", obj.numel)
        return None


def crafted(tensor):
    buf = io.BytesIO()
    _Pickler(buf, protocol=2).dump(collections.OrderedDict([("t", tensor)]))
    return buf.getvalue()


def main():
    out = sys.argv[1]
    os.makedirs(os.path.join(out, "expect"), exist_ok=True)
    g = torch.Generator().manual_seed(15)
    w = torch.randn(3, 4, generator=g)
    big = torch.randn(10, generator=g)
    lin = torch.nn.Linear(4, 2)
    with torch.no_grad():
        lin.weight.copy_(torch.randn(2, 4, generator=g))
        lin.bias.copy_(torch.randn(2, generator=g))
    sd = collections.OrderedDict()
    sd["w"] = w
    sd["w_t"] = w.t()                      # non-contiguous view of w's storage
    sd["slice"] = big[2:8:2]               # offset 2, stride 2
    sd["big"] = big
    sd["half"] = (torch.randn(2, 3, generator=g) * 100).half()
    sd["half_t"] = sd["half"].t()
    sd["bf16"] = torch.randn(5, generator=g).bfloat16()
    sd["scalar"] = torch.tensor(3.25)
    sd["param"] = torch.nn.Parameter(torch.randn(2, 2, generator=g))
    sd["empty"] = torch.zeros(0, 3)
    sd["lin"] = lin.state_dict()
    torch.save(sd, os.path.join(out, "sd.pth"))
    with zipfile.ZipFile(os.path.join(out, "sd.pth")) as z:
        pkl_name = [n for n in z.namelist() if n.endswith("/data.pkl")][0]
        with open(os.path.join(out, "sd.pkl"), "wb") as f:
            f.write(z.read(pkl_name))

    manifest = []
    flat = [(k, v) for k, v in sd.items() if not isinstance(v, dict)]
    flat += [(f"lin.{k}", v) for k, v in sd["lin"].items()]
    for name, t in flat:
        t = t.detach()
        t.float().contiguous().numpy().astype("<f4").tofile(os.path.join(out, "expect", name + ".f32"))
        manifest.append(" ".join([name, str(t.dtype).replace("torch.", "")] + [str(d) for d in t.shape]))
    with open(os.path.join(out, "expect", "manifest.txt"), "w") as f:
        f.write("\n".join(manifest) + "\n")

    # safetensors by hand: F32 w, F16 half, BF16 bf16 (raw bits from torch).
    header, blobs, at = {"__metadata__": {"format": "pt"}}, [], 0
    for name, dt in (("w", "F32"), ("half", "F16"), ("bf16", "BF16"), ("empty", "F32")):
        t = sd[name].contiguous()
        raw = t.view(torch.int16).numpy().tobytes() if dt == "BF16" else t.numpy().tobytes()
        header[name] = {"dtype": dt, "shape": list(t.shape), "data_offsets": [at, at + len(raw)]}
        blobs.append(raw)
        at += len(raw)
    text = json.dumps(header).encode()
    text += b" " * (-len(text) % 8)
    with open(os.path.join(out, "sd.safetensors"), "wb") as f:
        f.write(struct.pack("<Q", len(text)) + text + b"".join(blobs))

    torch.save(sd, os.path.join(out, "legacy.pth"), _use_new_zipfile_serialization=False)
    data16 = np.arange(4, dtype="<f4").tobytes()
    write_zip(os.path.join(out, "evil_os.pth"), b"\x80\x02cos\nsystem\nX\x04\x00\x00\x00echo\x85R.", {})
    write_zip(os.path.join(out, "evil_eval.pth"), b"\x80\x02cbuiltins\neval\nX\x03\x00\x00\x001+1\x85R.", {})
    write_zip(os.path.join(out, "evil_offset.pth"), crafted(_Tensor(_Storage(4), 3, (4,), (1,))), {"0": data16})
    write_zip(os.path.join(out, "evil_stride.pth"), crafted(_Tensor(_Storage(4), 0, (2, 2), (2, 2))), {"0": data16})
    write_zip(os.path.join(out, "evil_shape.pth"),
              crafted(_Tensor(_Storage(4), 0, (1 << 40, 1 << 40), (0, 0))), {"0": data16})
    write_zip(os.path.join(out, "evil_storage.pth"), crafted(_Tensor(_Storage(1 << 62), 0, (4,), (1,))), {"0": data16})
    write_zip(os.path.join(out, "evil_truncated.pth"), crafted(_Tensor(_Storage(4), 0, (4,), (1,))), {"0": data16[:12]})
    write_zip(os.path.join(out, "evil_missing.pth"), crafted(_Tensor(_Storage(4, "7"), 0, (4,), (1,))), {"0": data16})
    return 0


if __name__ == "__main__":
    sys.exit(main())
