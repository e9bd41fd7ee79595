"""Trains a depth network (Tiny+ by default) on simulated datasets.

Starts a run, or resumes it from its checkpoint, in ``RUNS/NAME/`` (outside
the repository; default ``/work/train-runs``):

* ``checkpoint.pt``: model, optimiser, position in the schedule (epoch, the
  step within it) and the log; written every ``--checkpoint-minutes`` and at
  each epoch's end, atomically (a temporary file renamed);
* ``best.pt``: the weights with the lowest validation error so far;
* ``log.jsonl``: one line per epoch's end and every ``--val-every`` steps
  (the epoch reached, mean training loss since the last line, validation
  mean E and share of rays with E > 3 %, steps, training seconds), and
  ``log.csv``, the same as a table;
* ``config.json``: the arguments the run started with (a resume keeps them).

Loss: the paper's smooth L1 on the inverse-depth index over the valid
ground-truth rays. Optimiser: Adam (see README.md). Augmentation: per image
a random gain and offset and Gaussian noise. Every random choice (weights,
order, crops, augmentation) comes from ``--seed`` and the step's position,
so a resumed run continues exactly as an uninterrupted one.

Validation: ``E = 100/N · |n − n*|`` (percent of the index range) over
valid ground-truth rays, ``n*`` the ground truth's index clamped into
``[0, N−1]``, as ``omnislam eval depth`` measures it, at the full grid.
"""

import argparse
import hashlib
import json
import math
import os
import sys
import time

import numpy as np
import torch
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from omnimvs.data import Dataset  # noqa: E402
from omnimvs.model import OmniMVSNet  # noqa: E402
from omnimvs.tables import lookup_tables  # noqa: E402

#: The simulator's ground-truth grid (``omnidepth_gt_640``).
GT_WIDTH, GT_HEIGHT = 640, 160


def index_of_inverse_depth(inv, min_depth, n):
    """Ground-truth index ``n*`` of inverse depths ``inv`` (1/m) for ``n``
    hypotheses from infinity to ``min_depth`` metres, clamped into
    ``[0, n−1]``, and the validity (finite, ≥ 0)."""
    step = (1.0 / min_depth) / (n - 1)
    valid = np.isfinite(inv) & (inv >= 0)
    idx = np.clip(np.where(valid, inv, 0) / step, 0, n - 1)
    return idx.astype(np.float32), valid


def depth_error(pred, target, valid, n):
    """Sum of ``E = 100/N·|n − n*|`` over valid rays, rays with E > 3 %,
    and the number of valid rays."""
    e = 100.0 / n * (pred - target).abs()[valid]
    return float(e.sum()), int((e > 3.0).sum()), int(valid.sum())


class TableCache:
    """The network's lookup tables per rig and grid, computed once and kept
    as ``.npy`` in a cache folder (a rig's tables at 640 × 160 × 96 spheres
    are 315 MB) and memory-mapped."""

    def __init__(self, folder):
        self.folder = folder
        self.mem = {}
        os.makedirs(folder, exist_ok=True)

    def get(self, ds, width, height, spheres):
        # The rig and the sweep's range decide the tables (not the frames).
        cfg = repr((ds.config.cameras, ds.config.min_depth)).encode()
        masks = b"".join(
            open(os.path.join(ds.root, c.invalid_mask), "rb").read()
            for c in ds.config.cameras
            if c.invalid_mask and os.path.exists(os.path.join(ds.root, c.invalid_mask))
        )
        key = hashlib.sha256(cfg + masks + f"{width}x{height}x{spheres}".encode()).hexdigest()[:16]
        if key in self.mem:
            return self.mem[key]
        path = os.path.join(self.folder, f"tables-{key}.npy")
        if not os.path.exists(path):
            t = lookup_tables(
                ds.config.cameras, ds.config.min_depth, width, height, spheres, ds.invalid_masks()
            )
            np.save(path + ".tmp.npy", t)
            os.replace(path + ".tmp.npy", path)
        self.mem[key] = np.load(path, mmap_mode="r")
        return self.mem[key]


def list_samples(roots):
    """``(dataset, frame)`` of every frame with ground truth in ``roots``."""
    out = []
    for r in roots:
        ds = Dataset(r)
        out.extend((ds, f) for f in ds.frames)
    return out


def augment(images, gen, a):
    """Random gain and offset per image, then Gaussian noise (σ drawn per
    image), on ``4 × 1 × Hi × Wi`` images in [0, 1]; clamped to [0, 1]."""
    k = images.shape[0]
    gain = 1.0 + (torch.rand(k, 1, 1, 1, generator=gen) * 2 - 1) * a.gain
    offset = (torch.rand(k, 1, 1, 1, generator=gen) * 2 - 1) * a.offset
    sigma = torch.rand(k, 1, 1, 1, generator=gen) * a.noise
    noise = torch.randn(images.shape, generator=gen) * sigma
    return torch.clamp(images * gain + offset + noise, 0.0, 1.0)


def sample_tensors(ds, frame, cache, a, n):
    """Images (``4 × 1 × Hi × Wi`` in [0, 1]), full-grid tables and the
    ground truth's index and validity (``H × W``) of one frame set."""
    images = torch.from_numpy(ds.images(frame).astype(np.float32) / 255.0)[:, None]
    tables = cache.get(ds, a.grid[0], a.grid[1], n // 2)
    gt = ds.ground_truth(frame)
    if gt.shape != (a.grid[1], a.grid[0]):
        raise ValueError(f"{ds.root}: ground truth {gt.shape}, grid {a.grid[:2]}")
    idx, valid = index_of_inverse_depth(gt, ds.config.min_depth, n)
    return images, tables, torch.from_numpy(idx), torch.from_numpy(valid)


def crop_window(gen, a):
    """A random window of the grid (``x0, y0``) for ``--crop``, or the whole
    grid."""
    w, h = a.grid[:2]
    cw, chh = a.crop
    x0 = int(torch.randint(0, w - cw + 1, (1,), generator=gen)) if cw < w else 0
    y0 = int(torch.randint(0, h - chh + 1, (1,), generator=gen)) if chh < h else 0
    return x0, y0


def step_generator(seed, epoch, step):
    """The generator of one step's random choices (crop, augmentation)."""
    return torch.Generator().manual_seed(seed * 1_000_003 + epoch * 10_007 + step)


def epoch_order(seed, epoch, count):
    """The order of the training samples in ``epoch``."""
    return np.random.default_rng([seed, epoch]).permutation(count).tolist()


def train_step(model, opt, images, tables, idx, valid, gen, a):
    """One optimiser step on one frame set; returns the loss."""
    x0, y0 = crop_window(gen, a)
    cw, chh = a.crop
    t = torch.from_numpy(np.ascontiguousarray(tables[:, :, y0 : y0 + chh, x0 : x0 + cw]))
    target = idx[y0 : y0 + chh, x0 : x0 + cw]
    mask = valid[y0 : y0 + chh, x0 : x0 + cw]
    imgs = augment(images, gen, a)
    model.train()
    opt.zero_grad(set_to_none=True)
    index, _ = model(imgs, t)
    loss = F.smooth_l1_loss(index[mask], target[mask])
    loss.backward()
    opt.step()
    return float(loss)


def validate(model, samples, cache, a, n):
    """Mean E and the share of rays with E > 3 % (percent) over ``samples``
    at the full grid, with the running BN statistics."""
    model.eval()
    se = s3 = cnt = 0
    with torch.no_grad():
        for ds, frame in samples:
            images, tables, idx, valid = sample_tensors(ds, frame, cache, a, n)
            index, _ = model(images, torch.from_numpy(np.ascontiguousarray(tables)))
            e, e3, c = depth_error(index, idx, valid, n)
            se, s3, cnt = se + e, s3 + e3, cnt + c
    return se / max(cnt, 1), 100.0 * s3 / max(cnt, 1)


def load_exported(model, path):
    """Loads a safetensors file written by ``omnimvs.export`` into ``model``: the same
    ``state_dict`` names less BN's ``num_batches_tracked``, which are the only keys it may lack."""
    from safetensors.torch import load_file

    try:
        missing, unexpected = model.load_state_dict(load_file(path), strict=False)
    except RuntimeError as e:  # tensors of other shapes: another channel width
        raise SystemExit(f"{path}: not weights of this network: {e}") from e
    missing = [k for k in missing if not k.endswith("num_batches_tracked")]
    if missing or unexpected:
        raise SystemExit(f"{path}: not weights of this network (missing {missing[:3]}, "
                         f"unexpected {unexpected[:3]})")


def save_atomic(obj, path):
    """``torch.save`` to a temporary file, then renamed over ``path``."""
    torch.save(obj, path + ".tmp")
    os.replace(path + ".tmp", path)


def write_logs(run, log):
    """``log.jsonl`` and ``log.csv`` of the epochs so far."""
    with open(os.path.join(run, "log.jsonl"), "w") as f:
        for e in log:
            f.write(json.dumps(e) + "\n")
    cols = ["epoch", "steps", "train_loss", "val_mean_e", "val_e_gt_3", "seconds"]
    with open(os.path.join(run, "log.csv"), "w") as f:
        f.write(",".join(cols) + "\n")
        for e in log:
            f.write(",".join(str(e[c]) for c in cols) + "\n")


def parse_args(argv=None):
    ap = argparse.ArgumentParser(description="train (or resume) a depth network")
    ap.add_argument("--name", default="tiny-things")
    ap.add_argument("--runs", default="/work/train-runs", help="folder of the runs (outside the repository)")
    ap.add_argument("--size", default="tiny")
    ap.add_argument("--train", nargs="+", help="training dataset folders")
    ap.add_argument("--val", nargs="*", default=[], help="validation dataset folders")
    ap.add_argument("--grid", type=int, nargs=3, default=[640, 160, 192], metavar=("W", "H", "N"))
    ap.add_argument("--crop", type=int, nargs=2, default=None, metavar=("W", "H"),
                    help="train on a random window of the grid (multiples of 32)")
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--lr", type=float, default=1e-3)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--gain", type=float, default=0.2, help="largest relative gain change")
    ap.add_argument("--offset", type=float, default=0.05, help="largest offset (grey/255)")
    ap.add_argument("--noise", type=float, default=0.02, help="largest noise σ (grey/255)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--checkpoint-minutes", type=float, default=5.0)
    ap.add_argument("--val-every", type=int, default=36,
                    help="validate and log every this many steps too (0: at epoch ends only)")
    ap.add_argument("--max-steps", type=int, default=None, help="stop after this many steps in all (tests)")
    ap.add_argument("--cache", default=None, help="table cache (default RUNS/cache)")
    ap.add_argument("--init-weights", default=None, metavar="FILE",
                    help="start from these weights (a safetensors file of omnimvs.export, such as "
                         "the shipped host_sim/src/depth/weights/tiny.safetensors) instead of a "
                         "random initialisation; the optimiser starts fresh")
    return ap.parse_args(argv)


def main(argv=None):
    a = parse_args(argv)
    run = os.path.join(a.runs, a.name)
    os.makedirs(run, exist_ok=True)
    cfg_path = os.path.join(run, "config.json")
    ckpt_path = os.path.join(run, "checkpoint.pt")
    resuming = os.path.exists(ckpt_path)
    if resuming:
        saved = json.load(open(cfg_path))
        for k in ("max_steps", "threads", "checkpoint_minutes", "epochs", "val_every"):
            saved[k] = getattr(a, k)
        a = argparse.Namespace(**saved)
    else:
        if not a.train:
            raise SystemExit("--train DATASET… is needed to start a run")
        json.dump(vars(a), open(cfg_path, "w"), indent=1)
    a.crop = tuple(a.crop) if a.crop else tuple(a.grid[:2])
    torch.set_num_threads(a.threads)
    torch.use_deterministic_algorithms(True)
    n = a.grid[2]
    torch.manual_seed(a.seed)
    model = OmniMVSNet(a.size)
    opt = torch.optim.Adam(model.parameters(), lr=a.lr)
    state = {"epoch": 0, "step_in_epoch": 0, "steps": 0, "log": [], "loss_sum": 0.0,
             "best": math.inf, "seconds": 0.0, "steps_at_log": 0}
    if not resuming and a.init_weights:
        load_exported(model, a.init_weights)
        print(f"initialised from {a.init_weights}", flush=True)
    if resuming:
        ck = torch.load(ckpt_path, weights_only=False)
        model.load_state_dict(ck["model"])
        opt.load_state_dict(ck["optimizer"])
        state = ck["state"]
        print(f"resumed {run} at epoch {state['epoch']} step {state['step_in_epoch']} "
              f"({state['steps']} steps in all)", flush=True)
    cache = TableCache(a.cache or os.path.join(a.runs, "cache"))
    train = list_samples(a.train)
    val = list_samples(a.val)
    print(f"{a.size}: {len(train)} training frame sets, {len(val)} validation; grid "
          f"{a.grid[0]}x{a.grid[1]}x{n}, crop {a.crop[0]}x{a.crop[1]}", flush=True)

    def checkpoint():
        save_atomic({"model": model.state_dict(), "optimizer": opt.state_dict(), "state": state,
                     "args": vars(a)}, ckpt_path)

    def log_point(end):
        """Validates, logs the point (mean training loss since the last
        one), keeps the best weights and checkpoints."""
        t0 = time.time()
        mean_e, e3 = validate(model, val, cache, a, n) if val else (float("nan"), float("nan"))
        count = state["steps"] - state.get("steps_at_log", 0)
        entry = {"epoch": round(state["epoch"] + state["step_in_epoch"] / len(train), 3),
                 "steps": state["steps"],
                 "train_loss": round(state["loss_sum"] / max(count, 1), 5),
                 "val_mean_e": round(mean_e, 4), "val_e_gt_3": round(e3, 3),
                 "seconds": round(state["seconds"], 1)}
        state["log"].append(entry)
        state["loss_sum"] = 0.0
        state["steps_at_log"] = state["steps"]
        print(f"epoch {entry['epoch']}: train loss {entry['train_loss']}, val mean E "
              f"{entry['val_mean_e']} %, E > 3 % {entry['val_e_gt_3']} % "
              f"(validation {time.time() - t0:.0f} s)", flush=True)
        if val and mean_e < state["best"]:
            state["best"] = mean_e
            save_atomic({"model": model.state_dict(), "entry": entry, "args": vars(a)},
                        os.path.join(run, "best.pt"))
        write_logs(run, state["log"])
        checkpoint()

    last_ck = time.time()
    while state["epoch"] < a.epochs:
        order = epoch_order(a.seed, state["epoch"], len(train))
        while state["step_in_epoch"] < len(order):
            if a.max_steps is not None and state["steps"] >= a.max_steps:
                checkpoint()
                return state
            i = state["step_in_epoch"]
            ds, frame = train[order[i]]
            t0 = time.time()
            images, tables, idx, valid = sample_tensors(ds, frame, cache, a, n)
            gen = step_generator(a.seed, state["epoch"], i)
            loss = train_step(model, opt, images, tables, idx, valid, gen, a)
            dt = time.time() - t0
            state["seconds"] += dt
            state["loss_sum"] += loss
            state["step_in_epoch"] += 1
            state["steps"] += 1
            print(f"epoch {state['epoch']} step {i + 1}/{len(order)} loss {loss:.4f} "
                  f"({dt:.1f} s)", flush=True)
            end = state["step_in_epoch"] == len(order)
            if end or (a.val_every and state["steps"] % a.val_every == 0):
                log_point(end)
                last_ck = time.time()
            elif time.time() - last_ck > 60 * a.checkpoint_minutes:
                checkpoint()
                last_ck = time.time()
        state["epoch"] += 1
        state["step_in_epoch"] = 0
        checkpoint()
    return state


if __name__ == "__main__":
    main()
