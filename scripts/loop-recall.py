#!/usr/bin/env python3
"""Recall and precision of the loop closer on a simulated route.

A keyframe is at a revisited place when an earlier keyframe lies within R metres of it
(ground truth) and more than EXCL metres of path back (the detector's exclusion, 20 m); the
recall is the share of those keyframes that got a loop (as the query). A loop is false when
its two keyframes are farther than R metres apart (ground truth). Reads DATA/trajectory_gt.tum,
OUT/keyframes.tum and OUT/loops.json of `omnislam run`.

usage: scripts/loop-recall.py DATA OUT [--radius R] [--exclusion EXCL]
"""
import argparse
import json
import math

from tum import positions


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('data')
    ap.add_argument('out')
    ap.add_argument('--radius', type=float, default=10.0, help='metres (default 10)')
    ap.add_argument('--exclusion', type=float, default=20.0, help='metres of path (default 20)')
    a = ap.parse_args()
    gt = positions(f'{a.data}/trajectory_gt.tum', 3)
    stamps = sorted(positions(f'{a.out}/keyframes.tum', 3))
    missing = [t for t in stamps if t not in gt]
    if missing:
        raise SystemExit(f'{a.out}/keyframes.tum: {len(missing)} stamps without ground truth')
    p = [gt[t] for t in stamps]
    path = [0.0]
    for k in range(1, len(p)):
        path.append(path[-1] + math.dist(p[k], p[k - 1]))
    revisit = [k for k in range(len(p))
               if any(path[k] - path[j] > a.exclusion and math.dist(p[k], p[j]) < a.radius
                      for j in range(k))]
    with open(f'{a.out}/loops.json') as f:
        loops = json.load(f)
    closed = {l['query'] for l in loops}
    hit = sum(1 for k in revisit if k in closed)
    false = sum(1 for l in loops if math.dist(p[l['query']], p[l['candidate']]) > a.radius)
    recall = hit / len(revisit) if revisit else None
    print(json.dumps({
        'keyframes': len(p),
        'at_revisited_place': len(revisit),
        'closed': hit,
        'recall': recall,
        'loops': len(loops),
        'false_loops': false,
        'radius_m': a.radius,
        'exclusion_m': a.exclusion,
    }, indent=2))


if __name__ == '__main__':
    main()
