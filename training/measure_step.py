"""Measures the cost of one training step (forward + backward + Adam update,
batch 1) and of one forward pass of a network size at a grid size, on the
CPU with a given number of threads. Inputs are random (the cost does not
depend on the values); every table entry is seen. Prints CPU seconds (the
figure that holds on a shared machine) and wall seconds.

Run from ``training/``::

    nice -n 19 python measure_step.py --size tiny --grid 640 160 192 --image 800 768 --threads 1
"""

import argparse
import resource
import time

import torch
import torch.nn.functional as F

from omnimvs.model import OmniMVSNet


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--size", default="tiny")
    ap.add_argument("--grid", type=int, nargs=3, default=[640, 160, 192], metavar=("W", "H", "N"))
    ap.add_argument("--image", type=int, nargs=2, default=[800, 768], metavar=("WI", "HI"))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--steps", type=int, default=3, help="timed steps after one warm-up")
    a = ap.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(0)
    w, h, n = a.grid
    wi, hi = a.image
    model = OmniMVSNet(a.size)
    opt = torch.optim.Adam(model.parameters(), lr=1e-3)
    images = torch.rand(4, 1, hi, wi)
    tables = torch.stack(
        [torch.rand(4, n // 2, h, w) * (wi - 1), torch.rand(4, n // 2, h, w) * (hi - 1)], -1
    )
    target = torch.rand(h, w) * (n - 1)

    def step():
        opt.zero_grad(set_to_none=True)
        index, _ = model(images, tables)
        loss = F.smooth_l1_loss(index, target)
        loss.backward()
        opt.step()

    step()
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(a.steps):
        step()
    train = (time.perf_counter() - t0) / a.steps
    train_cpu = (time.process_time() - c0) / a.steps
    model.eval()
    with torch.no_grad():
        t0, c0 = time.perf_counter(), time.process_time()
        model(images, tables)
        fwd = time.perf_counter() - t0
        fwd_cpu = time.process_time() - c0
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(
        f"{a.size} grid {w}x{h}x{n} images {wi}x{hi} threads {a.threads}: "
        f"train step {train_cpu:.2f} s CPU ({train:.2f} s wall), "
        f"forward {fwd_cpu:.2f} s CPU ({fwd:.2f} s wall), peak RSS {rss:.0f} MiB"
    )


if __name__ == "__main__":
    main()
