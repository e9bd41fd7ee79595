#!/usr/bin/env python3
"""Open3D's TSDF integration on the frames of `omnislam bench tsdf`, for a
figure beside ours measured on the same input.

    omnislam bench tsdf --frames 6 --voxels 0.15,0.05 --dump-frames /tmp/tsdf-frames
    /work/venv-o3d/bin/python scripts/bench-open3d.py /tmp/tsdf-frames --voxels 0.15,0.05

The bench's frames are 640x160 equirectangular inverse-depth maps (latitude
+-45 deg, 0 = no surface) with their rig poses (`frames.json`, T_world_rig as
a row-major 4x4, rig frame x right, y down, z forward). Open3D integrates
pinhole depth images, so each frame is resampled (nearest pixel, untimed)
into four 160x160 pinhole views of 90 deg field of view looking at yaw 0,
90, 180 and 270 deg: the same number of pixels per frame (102 400). The
views cover latitudes up to +-45 deg in their centre columns but only
+-35.3 deg at their edges, so they see a little less than the equirectangular
frame.

Open3D's VoxelBlockGrid (tsdf, weight; 8^3-voxel blocks as ours) integrates
each view with truncation 3 voxels (ours: delta = 3v) and depths up to
--max-range metres. It has no free-space carving beyond the truncation band
and no clearing of sky pixels: it does less work per frame than ours.

Printed (JSON): per voxel size the integration time per frame (wall clock,
and the process's CPU time as `cpu_ms_per_frame`, comparable to the bench's
thread CPU time with one thread; blocks found with
compute_unique_block_coordinates and integrated, all four views), the mesh
extraction time and the mesh's vertex count (Open3D's default weight
threshold 3; ours meshes voxels with more than 3 observations).
--threads sets OpenMP's thread count (default 1: one core, as our bench).
"""

import argparse
import json
import math
import os
import sys
import time


def parse_args():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("frames", help="folder written by `omnislam bench tsdf --dump-frames`")
    ap.add_argument("--voxels", default="0.15,0.05", help="comma-separated voxel sizes, metres")
    ap.add_argument("--max-range", type=float, default=30.0, help="largest depth integrated, metres")
    ap.add_argument("--threads", type=int, default=1, help="OpenMP threads (1: one core)")
    ap.add_argument("--face", type=int, default=160, help="side of each pinhole view, pixels")
    return ap.parse_args()


def yaw_matrix(yaw):
    """Rotation about the rig's y axis (down): camera z forward turned by yaw."""
    c, s = math.cos(yaw), math.sin(yaw)
    return [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]


def main():
    args = parse_args()
    os.environ["OMP_NUM_THREADS"] = str(args.threads)
    import numpy as np
    import open3d as o3d
    import open3d.core as o3c

    with open(os.path.join(args.frames, "frames.json")) as f:
        meta = json.load(f)
    w, h, phi_max = meta["width"], meta["height"], meta["max_latitude"]
    n = args.face
    f_px = (n / 2.0) / math.tan(math.radians(45.0))
    cx = cy = (n - 1) / 2.0
    # Per view: the rig-frame direction of every pixel and where it falls
    # in the equirectangular frame (the design's convention).
    u, v = np.meshgrid(np.arange(n, dtype=np.float64), np.arange(n, dtype=np.float64))
    cam = np.stack([(u - cx) / f_px, (v - cy) / f_px, np.ones_like(u)], axis=-1)
    norm = np.linalg.norm(cam, axis=-1)
    views = []
    for k in range(4):
        r = np.array(yaw_matrix(k * math.pi / 2.0))
        d = cam @ r.T  # rig frame
        lam = np.arctan2(d[..., 0], d[..., 2])
        phi = np.arctan2(d[..., 1], np.hypot(d[..., 0], d[..., 2]))
        col = np.rint((lam + math.pi) * w / (2.0 * math.pi)).astype(np.int64) % w
        half = (h - 1) / 2.0
        rowf = phi / phi_max * half + half
        inside = (rowf >= -0.5) & (rowf <= h - 0.5)
        row = np.clip(np.rint(rowf).astype(np.int64), 0, h - 1)
        t_rig_cam = np.eye(4)
        t_rig_cam[:3, :3] = r
        views.append((col, row, inside, t_rig_cam))
    frames = []
    for fr in meta["frames"]:
        inv = np.fromfile(os.path.join(args.frames, fr["file"]), dtype="<f4").reshape(h, w)
        t_world_rig = np.array(fr["T_world_rig"], dtype=np.float64).reshape(4, 4)
        imgs = []
        for col, row, inside, t_rig_cam in views:
            iv = inv[row, col].astype(np.float64)
            with np.errstate(divide="ignore"):
                rng = np.where((iv > 0) & inside, 1.0 / iv, 0.0)
            depth = (rng / norm).astype(np.float32)  # z along the optical axis
            depth[(rng <= 0) | (rng > args.max_range)] = 0.0
            extrinsic = np.linalg.inv(t_world_rig @ t_rig_cam)  # world -> camera
            imgs.append(
                (
                    o3d.t.geometry.Image(o3c.Tensor(np.ascontiguousarray(depth))),
                    o3c.Tensor(extrinsic, o3c.float64),
                )
            )
        frames.append(imgs)
    intrinsic = o3c.Tensor([[f_px, 0, cx], [0, f_px, cy], [0, 0, 1]], o3c.float64)
    results = []
    for vs in [float(x) for x in args.voxels.split(",")]:
        block_count = int(60000 * (0.15 / vs) ** 3) + 10000
        vbg = o3d.t.geometry.VoxelBlockGrid(
            attr_names=("tsdf", "weight"),
            attr_dtypes=(o3c.float32, o3c.float32),
            attr_channels=((1), (1)),
            voxel_size=vs,
            block_resolution=8,
            block_count=block_count,
            device=o3c.Device("CPU:0"),
        )
        times, cpu = [], []
        for imgs in frames:
            c0 = time.process_time()
            t0 = time.perf_counter()
            for depth, extrinsic in imgs:
                coords = vbg.compute_unique_block_coordinates(
                    depth, intrinsic, extrinsic, 1.0, args.max_range, trunc_voxel_multiplier=3.0
                )
                vbg.integrate(
                    coords, depth, intrinsic, extrinsic, 1.0, args.max_range,
                    trunc_voxel_multiplier=3.0,
                )
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        t0 = time.perf_counter()
        try:
            vertices = int(vbg.extract_triangle_mesh().vertex.positions.shape[0])
        except RuntimeError:  # Open3D refuses to build an empty mesh
            vertices = 0
        mesh_s = time.perf_counter() - t0
        results.append(
            {
                "voxel_size": vs,
                "frames": len(frames),
                "ms_per_frame": 1e3 * sum(times) / len(times),
                "ms_per_frame_max": 1e3 * max(times),
                "cpu_ms_per_frame": 1e3 * sum(cpu) / len(cpu),
                "meshing_ms": 1e3 * mesh_s,
                "vertices": vertices,
                "blocks": int(vbg.hashmap().size()),
            }
        )
    json.dump(
        {
            "open3d": o3d.__version__,
            "threads": args.threads,
            "views_per_frame": 4,
            "view_size": [n, n],
            "max_range_m": args.max_range,
            "results": results,
        },
        sys.stdout,
        indent=2,
    )
    print()


if __name__ == "__main__":
    main()
