"""Generates the parity fixture of the Rust network code.

A network with random weights at a reduced size (``CH`` = 2, a 128 × 64 grid,
N = 32, four 96 × 80 images), its inputs, every stage's output and the final
index and confidence maps, in one safetensors file:

* the weights under their export names (``omnimvs.export``), float32;
* ``input.images``: ``4 × Hi × Wi`` uint8 grey images (the network sees
  ``grey / 255``);
* the lookup tables are not stored (4 MB): they follow an exact formula in
  dyadic numbers (``fixture_tables``) that the Rust test repeats bit for bit,
  with its constants in the metadata;
* ``stage.NAME``: the stage's output flattened in PyTorch's order, sampled
  every ``stride.NAME`` (metadata) entries, float32; ``index`` and
  ``confidence`` whole (``H × W``).

BN's running statistics are set from one pass over the fixture's input (as
after training) so that every stage stays near unit scale, and the last
deconv's weights are scaled so that the softmax is peaked. Run from
``training/``: ``python make_fixture.py fixtures/nn_fixture.safetensors``.
"""

import argparse
import json

import numpy as np
import torch
from safetensors.numpy import save_file

from omnimvs.export import FORMAT, weight_tensors
from omnimvs.model import OmniMVSNet

CH = 2
W, H, N = 128, 64, 32
WI, HI = 96, 80
#: Table constants (dyadic: every table value is exact in float32).
ALPHA, BETA, GAMMA, DELTA = 0.9375, 0.25, 1.125, 0.125
#: Entries kept per stage.
SAMPLES = 1024
SEED = 20


def fixture_tables():
    """``4 × N/2 × H × W × 2`` tables: camera ``k`` looks at longitude offset
    ``k·W/4`` and sees ``|s| < 3W/8`` columns around it (NaN elsewhere);
    ``u = (Wi−1)/2 + s·α ± n·β`` (+ for even cameras), ``v = (Hi−1)/2 +
    (y − (H−1)/2)·γ + n·δ·(k − 3/2)``. Values may leave the image: the
    sweep clamps them into the feature map."""
    s_count = N // 2
    t = np.full((4, s_count, H, W, 2), np.nan, dtype=np.float32)
    x = np.arange(W)
    y = np.arange(H, dtype=np.float32)
    for k in range(4):
        s = ((x - k * W // 4 + W // 2) % W) - W // 2
        valid = 8 * np.abs(s) < 3 * W
        sign = 1.0 if k % 2 == 0 else -1.0
        for n in range(s_count):
            u = np.float32((WI - 1) / 2) + s.astype(np.float32) * np.float32(ALPHA)
            u = u + np.float32(n * BETA * sign)
            v = np.float32((HI - 1) / 2) + (y - np.float32((H - 1) / 2)) * np.float32(GAMMA)
            v = v + np.float32(n * DELTA * (k - 1.5))
            uu = np.where(valid[None, :], u[None, :], np.nan)
            t[k, n, :, :, 0] = np.broadcast_to(uu, (H, W))
            t[k, n, :, :, 1] = np.where(valid[None, :], v[:, None], np.nan)
    return t


def fixture_images(rng):
    """Smooth random texture plus noise, ``4 × Hi × Wi`` uint8."""
    yy, xx = np.mgrid[0:HI, 0:WI].astype(np.float64)
    out = np.zeros((4, HI, WI), dtype=np.uint8)
    for k in range(4):
        f = np.zeros((HI, WI))
        for _ in range(6):
            a, b, c = rng.uniform(0.05, 0.6, 3)
            f += np.sin(a * xx + b * yy + c * 7.0)
        f = 128 + 30 * f + rng.normal(0, 12, (HI, WI))
        out[k] = np.clip(f, 0, 255).astype(np.uint8)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("out")
    a = ap.parse_args()
    torch.manual_seed(SEED)
    rng = np.random.default_rng(SEED)
    torch.set_num_threads(2)

    model = OmniMVSNet(CH)
    for m in model.modules():
        if isinstance(m, torch.nn.modules.batchnorm._BatchNorm):
            with torch.no_grad():
                m.weight.uniform_(0.5, 1.5)
                m.bias.uniform_(-0.2, 0.2)
            m.momentum = None  # cumulative: one pass gives the pass's statistics
            m.reset_running_stats()
    with torch.no_grad():
        model.cost.last.weight.mul_(8.0)
        model.cost.last.bias.uniform_(-0.5, 0.5)

    images_u8 = fixture_images(rng)
    images = torch.from_numpy(images_u8.astype(np.float32) / 255.0)[:, None]
    tables = torch.from_numpy(fixture_tables())

    with torch.no_grad():
        model.train()
        model(images, tables)  # sets BN's running statistics
        model.eval()
        stages = {}
        model(images, tables, stages)

    tensors = {k: v.numpy() for k, v in weight_tensors(model).items()}
    tensors["input.images"] = images_u8
    meta = {
        "format": FORMAT,
        "channels": str(CH),
        "bn_eps": "1e-5",
        "grid": json.dumps({"width": W, "height": H, "count": N}),
        "image": json.dumps({"width": WI, "height": HI}),
        "tables": json.dumps({"alpha": ALPHA, "beta": BETA, "gamma": GAMMA, "delta": DELTA}),
    }
    for name, t in stages.items():
        flat = t.detach().numpy().astype(np.float32).reshape(-1)
        if name in ("index", "confidence"):
            stride = 1
        else:
            stride = max(1, flat.size // SAMPLES)
        tensors[f"stage.{name}"] = np.ascontiguousarray(flat[::stride])
        meta[f"stride.{name}"] = str(stride)
        meta[f"shape.{name}"] = json.dumps(list(t.shape))
        print(f"{name:12s} {str(list(t.shape)):28s} |max| {float(t.abs().max()):9.4f}")
    idx = stages["index"]
    print(f"index range {float(idx.min()):.2f}..{float(idx.max()):.2f}, "
          f"mean confidence {float(stages['confidence'].mean()):.3f}")
    save_file(tensors, a.out, metadata=meta)


if __name__ == "__main__":
    main()
