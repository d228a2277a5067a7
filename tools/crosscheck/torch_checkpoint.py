#!/usr/bin/env python3
"""Writes a model.safetensors as a torch.save checkpoint would, without torch (an independent
writer for the import tests: CPython's own pickle and zipfile, torch's two layouts).

  torch_checkpoint.py MODEL.safetensors OUT.pth [--layout zip|legacy] [--dtype f32|f16]
                      [--wrap] [--prefix module.] [--batchnorm-counts]
  torch_checkpoint.py --optimizer OUT.pth      an optimizer's state dict instead
  torch_checkpoint.py --evil OUT.pth MARKER    a pickle that would create MARKER if executed
  torch_checkpoint.py --shared N OUT.pth       N tensors that all view one 8 MB storage whole

The zip layout (PyTorch >= 1.6): stored entries <stem>/data.pkl, <stem>/data/<key>,
<stem>/version, <stem>/byteorder; a storage's persistent id is ('storage', torch.FloatStorage,
key, 'cpu', numel). The legacy layout (PyTorch 0.4-1.5): pickles of the magic number, 1001, the
system info and the object (ids ('storage', type, key, 'cpu', numel, None)), the sorted storage
keys, then per key its element count (int64) and bytes. Tensors are rebuilt by
torch._utils._rebuild_tensor_v2(storage, 0, size, stride, False, OrderedDict()), the state dict
is an OrderedDict with a _metadata attribute, protocol 2: what torch.save writes."""
import collections
import io
import pickle
import struct
import sys
import types
import zipfile
from pathlib import Path

import numpy as np

# Stand-ins for the torch names a checkpoint refers to; pickle records them by module and name.
torch = types.ModuleType("torch")
torch_utils = types.ModuleType("torch._utils")
sys.modules["torch"], sys.modules["torch._utils"] = torch, torch_utils


def _rebuild_tensor_v2(*args):
    raise RuntimeError("only ever pickled by name")


_rebuild_tensor_v2.__module__ = "torch._utils"
torch_utils._rebuild_tensor_v2 = _rebuild_tensor_v2
STORAGE_TYPES = {}
for name, dtype in [("FloatStorage", "<f4"), ("HalfStorage", "<f2"), ("LongStorage", "<i8")]:
    cls = type(name, (), {"__module__": "torch"})
    setattr(torch, name, cls)
    STORAGE_TYPES[np.dtype(dtype)] = cls


class Storage:
    def __init__(self, key, array):
        self.key, self.array = key, array


class Tensor:
    def __init__(self, storage, shape):
        self.storage, self.shape = storage, shape

    def __reduce__(self):
        stride, acc = [], 1
        for d in reversed(self.shape):
            stride.insert(0, acc)
            acc *= d
        return (_rebuild_tensor_v2, (self.storage, 0, tuple(self.shape), tuple(stride), False, collections.OrderedDict()))


class Pickler(pickle.Pickler):
    legacy = False

    def persistent_id(self, obj):
        if isinstance(obj, Storage):
            t = ("storage", STORAGE_TYPES[obj.array.dtype], obj.key, "cpu", obj.array.size)
            return t + (None,) if self.legacy else t
        return None


def state_dict(model, dtype, prefix, counts):
    from safetensors.numpy import load_file

    sd, storages = collections.OrderedDict(), []
    for name, a in load_file(model).items():
        if a.dtype != np.float32 or dtype == "f16":
            a = a.astype("<f2" if dtype == "f16" else "<f4")
        s = Storage(str(len(storages)), np.ascontiguousarray(a))
        storages.append(s)
        sd[prefix + name] = Tensor(s, list(a.shape))
        if counts and name.endswith(".1.running_var"):
            c = Storage(str(len(storages)), np.array([123], dtype="<i8"))
            storages.append(c)
            sd[prefix + name.replace("running_var", "num_batches_tracked")] = Tensor(c, [])
    sd._metadata = collections.OrderedDict([("", {"version": 1})])
    return sd, storages


def dumps(obj, legacy=False):
    buf = io.BytesIO()
    p = Pickler(buf, protocol=2)
    p.legacy = legacy
    p.dump(obj)
    return buf.getvalue()


def write_zip(out, obj, storages):
    stem = Path(out).stem
    with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED) as z:
        z.writestr(f"{stem}/data.pkl", dumps(obj))
        z.writestr(f"{stem}/byteorder", "little")
        for s in storages:
            z.writestr(f"{stem}/data/{s.key}", s.array.tobytes())
        z.writestr(f"{stem}/version", "3\n")


def write_legacy(out, obj, storages):
    with open(out, "wb") as f:
        f.write(pickle.dumps(0x1950A86A20F9469CFC6C, protocol=2))
        f.write(pickle.dumps(1001, protocol=2))
        f.write(pickle.dumps({"protocol_version": 1001, "little_endian": True, "type_sizes": {"short": 2, "int": 4, "long": 4}}, protocol=2))
        f.write(dumps(obj, legacy=True))
        keys = sorted(s.key for s in storages)
        f.write(pickle.dumps(keys, protocol=2))
        by_key = {s.key: s for s in storages}
        for k in keys:
            f.write(struct.pack("<q", by_key[k].array.size))
            f.write(by_key[k].array.tobytes())


class Evil:
    """Would run a shell command when unpickled by pickle.load."""

    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        import os

        return (os.system, (f"touch {self.marker}",))


def main(argv):
    args, flags = [], {}
    it = iter(argv)
    for a in it:
        if a in ("--layout", "--dtype", "--prefix", "--shared"):
            flags[a] = next(it)
        elif a.startswith("--"):
            flags[a] = True
        else:
            args.append(a)
    layout = flags.get("--layout", "zip")
    write = write_zip if layout == "zip" else write_legacy
    if "--optimizer" in flags:
        obj = {"state": {0: {"sum": 1.0}}, "param_groups": [{"lr": 0.0005, "params": [0]}]}
        write(args[0], obj, [])
    elif "--shared" in flags:
        one = Storage("0", np.zeros(2 << 20, dtype="<f4"))
        sd = collections.OrderedDict((f"conv{k}.0.weight", Tensor(one, [2 << 20])) for k in range(int(flags["--shared"])))
        write(args[0], sd, [one])
    elif "--evil" in flags:
        write(args[0], collections.OrderedDict([("conv1.0.weight", Evil(args[1]))]), [])
    else:
        sd, storages = state_dict(args[0], flags.get("--dtype", "f32"), flags.get("--prefix", ""), "--batchnorm-counts" in flags)
        obj = {"epoch": 7, "state_dict": sd} if "--wrap" in flags else sd
        write(args[1], obj, storages)


if __name__ == "__main__":
    main(sys.argv[1:])
