#!/usr/bin/env python3
"""Scale of an estimated trajectory's steps against the ground truth.

For every pair of consecutive poses (or poses K apart) matched by timestamp, the ratio of the
estimated step length to the true one; prints the median and mean ratio and the ratio of the
summed lengths. A metric odometry without scale error gives 1; below 1 the estimate shrinks
the path. Reads two TUM files (`timestamp tx ty tz qx qy qz qw`).

usage: scripts/step-scale.py EST GT [--every K]
"""
import argparse
import math
import statistics

from tum import positions


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("est")
    parser.add_argument("gt")
    parser.add_argument("--every", type=int, default=1, help="step over K poses (default 1)")
    args = parser.parse_args()
    if args.every < 1:
        raise SystemExit("--every must be at least 1")
    est, gt = positions(args.est, 6), positions(args.gt, 6)
    stamps = sorted(t for t in est if t in gt)
    ratios, sum_est, sum_gt = [], 0.0, 0.0
    for a, b in zip(stamps, stamps[args.every:]):
        g = math.dist(gt[a], gt[b])
        if g < 1e-6:
            continue
        e = math.dist(est[a], est[b])
        ratios.append(e / g)
        sum_est += e
        sum_gt += g
    if not ratios:
        raise SystemExit("no moving steps matched by timestamp")
    print(f"steps {len(ratios)}  median ratio {statistics.median(ratios):.5f}  "
          f"mean {statistics.fmean(ratios):.5f}  path {sum_est / sum_gt:.5f}")


if __name__ == "__main__":
    main()
