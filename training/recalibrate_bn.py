"""Re-estimates a checkpoint's BN statistics at the full grid ("precise BN").

Training runs on batch-1 windows of the grid, so BN's running statistics
(momentum 0.1) follow the last few windows: noisy, and of windows rather
than of the whole grid the network sees at inference. This pass resets
them and averages the batch statistics of whole frame sets (the full grid,
no augmentation, no gradient) with equal weights, then validates. The
weights themselves are unchanged.

Run from ``training/``::

    python recalibrate_bn.py --checkpoint RUN/best.pt --out RUN/best_bn.pt \\
        --frames 12 --train DATASETS… --val DATASETS…
"""

import argparse
import os
import sys

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from omnimvs.model import OmniMVSNet  # noqa: E402
from train import TableCache, epoch_order, list_samples, sample_tensors, save_atomic, validate  # noqa: E402


def recalibrate(model, samples, cache, a, n):
    """Resets every BN's running statistics and sets them to the equal-weight
    mean of the batch statistics over ``samples`` (full grid)."""
    bns = [m for m in model.modules() if isinstance(m, torch.nn.modules.batchnorm._BatchNorm)]
    for m in bns:
        m.reset_running_stats()
        m.momentum = None  # cumulative average
    model.train()
    with torch.no_grad():
        for ds, frame in samples:
            images, tables, _, _ = sample_tensors(ds, frame, cache, a, n)
            model(images, torch.from_numpy(np.ascontiguousarray(tables)))
    for m in bns:
        m.momentum = 0.1


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--frames", type=int, default=12, help="training frame sets averaged")
    ap.add_argument("--train", nargs="+", required=True)
    ap.add_argument("--val", nargs="*", default=[])
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--cache", default="/work/train-runs/cache")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    ck = torch.load(a.checkpoint, weights_only=False)
    args = argparse.Namespace(**ck["args"])
    n = args.grid[2]
    model = OmniMVSNet(args.size)
    model.load_state_dict(ck["model"])
    cache = TableCache(a.cache)
    train = list_samples(a.train)
    pick = [train[i] for i in epoch_order(a.seed, 10_000, len(train))[: a.frames]]
    val = list_samples(a.val)
    print(f"before: {ck.get('entry')}", flush=True)
    recalibrate(model, pick, cache, args, n)
    entry = {"bn_frames": len(pick)}
    if val:
        after = validate(model, val, cache, args, n)
        print(f"after: val mean E {after[0]:.4f} %, E > 3 % {after[1]:.3f} %", flush=True)
        entry.update(val_mean_e=round(after[0], 4), val_e_gt_3=round(after[1], 3))
    save_atomic({"model": model.state_dict(), "entry": {**ck.get("entry", {}), "recalibrated": entry},
                 "args": ck["args"]}, a.out)


if __name__ == "__main__":
    main()
