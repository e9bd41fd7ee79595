"""The network's sweep lookup tables in numpy, as host_sim's network path
builds them (``host_sim::depth::net_depth``: ``core::sweep::lookup`` at
``N/2`` spheres over the classical sweep's inverse-depth range, masked by
each camera's field of view less its invalid mask with the bilinear
footprint rule of ``host_sim::depth::masks``).

* Grid (``core::sweep::equirect``): ray of pixel ``(x, y)`` at longitude
  ``λ = 2πx/W − π`` and latitude ``φ = (y − (H−1)/2)/((H−1)/2)·π/4``,
  ``(cos φ sin λ, sin φ, cos φ cos λ)`` in the rig frame.
* Hypotheses (``core::sweep::hypotheses``): inverse depth
  ``i·(1/min_depth)/(S−1)`` for sphere ``i`` of ``S``; the network's
  ``S = N/2`` spheres span the same range as the ``N`` hypotheses.
* Camera point ``p_cam ∝ R_rig_camᵀ·(ray − inv·t_rig_cam)``, projected by
  the exact inverse of OCamCalib's ``cam2world`` (Newton from
  ``inv_poly``, ``core::camera::ocam``); outside the field of view or the
  image: NaN.
* Entries whose bilinear footprint (the four pixels around
  ``floor(u), floor(v)``, clamped) leaves the camera's mask are NaN.

Tables are ``4 × S × H × W × 2`` float32 image pixels ``(col, row)``.
"""

import numpy as np

#: Largest latitude of the grid, radians (the design's ±45°).
MAX_LATITUDE = np.pi / 4
#: Newton iterations of the exact OCam projection (as core's).
NEWTON_ITERATIONS = 12


def rodrigues(aa):
    """Rotation matrix of an axis-angle vector (radians)."""
    aa = np.asarray(aa, np.float64)
    th = np.linalg.norm(aa)
    k = np.array([[0, -aa[2], aa[1]], [aa[2], 0, -aa[0]], [-aa[1], aa[0], 0]])
    if th < 1e-12:
        return np.eye(3) + k
    k = k / th
    return np.eye(3) + np.sin(th) * k + (1 - np.cos(th)) * (k @ k)


def grid_rays(width, height):
    """``H × W × 3`` unit rays of the equirectangular grid, rig frame."""
    lam = 2 * np.pi * np.arange(width, dtype=np.float64) / width - np.pi
    half = (height - 1) / 2
    phi = (np.arange(height, dtype=np.float64) - half) / half * MAX_LATITUDE
    lam, phi = np.meshgrid(lam, phi)
    return np.stack([np.cos(phi) * np.sin(lam), np.sin(phi), np.cos(phi) * np.cos(lam)], -1)


def _horner(coeffs, x):
    p = np.zeros_like(x)
    for c in reversed(coeffs):
        p = p * x + c
    return p


def _horner_d(coeffs, x):
    p, dp = np.zeros_like(x), np.zeros_like(x)
    for c in reversed(coeffs):
        dp = dp * x + p
        p = p * x + c
    return p, dp


def in_size(cam, u, v):
    """Whether pixels ``(u, v)`` lie in the image (``[−½, size − ½)``)."""
    w, h = cam.size
    return (u >= -0.5) & (v >= -0.5) & (u < w - 0.5) & (v < h - 0.5)


def project(cam, p):
    """Pixels ``(u, v)`` (col, row) of camera-frame points ``p`` (``… × 3``),
    NaN where the camera does not see them."""
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    ok = np.isfinite(p).all(-1) & ((p * p).sum(-1) > 0)
    ok &= np.arctan2(np.hypot(x, y), z) <= 0.5 * cam.max_fov
    xs, ys, zs = y, x, -z
    n = np.hypot(xs, ys)
    theta = np.arctan2(zs, n)
    s, c = np.sin(theta), np.cos(theta)
    rho = np.maximum(_horner(cam.inv_poly, theta), 0.0)
    converged = np.zeros(rho.shape, bool)
    for _ in range(NEWTON_ITERATIONS):
        pv, dp = _horner_d(cam.poly, rho)
        f = pv * c - rho * s
        df = dp * c - s
        ok &= converged | (np.abs(df) > 1e-12)
        active = ~converged & ok
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(active, f / df, 0.0)
        rho = np.where(active, rho - step, rho)
        converged |= active & (np.abs(step) <= 1e-13 * (1 + np.abs(rho)))
    ok &= converged & (rho >= 0) & np.isfinite(rho)
    pv, dp = _horner_d(cam.poly, rho)
    with np.errstate(divide="ignore", invalid="ignore"):
        drho = (pv * s + rho * c) / (dp * c - s)
        ux = np.where(n > 0, xs / n, 0.0)
        uy = np.where(n > 0, ys / n, 0.0)
    ok &= drho > 0
    a, b = ux * rho, uy * rho
    cc, d, e = cam.affine
    u = e * a + b + cam.center[1]
    v = cc * a + d * b + cam.center[0]
    ok &= in_size(cam, u, v)
    return np.where(ok, u, np.nan), np.where(ok, v, np.nan)


def unproject_ok(cam):
    """The field-of-view mask of ``cam`` (``Hi × Wi`` bool): pixels whose
    unprojection exists within ``max_fov``."""
    w, h = cam.size
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    cc, d, e = cam.affine
    inv_det = 1 / (cc - d * e)
    dr, dc = v - cam.center[0], u - cam.center[1]
    xs = inv_det * (dr - d * dc)
    ys = inv_det * (-e * dr + cc * dc)
    zs = _horner(cam.poly, np.hypot(xs, ys))
    ray = np.stack([ys, xs, -zs], -1)
    norm = np.linalg.norm(ray, axis=-1)
    ang = np.arctan2(np.hypot(ray[..., 0], ray[..., 1]), ray[..., 2])
    return (norm > 0) & np.isfinite(norm) & (ang <= 0.5 * cam.max_fov)


def sweep_masks(cameras, invalid):
    """Per camera the sweep mask (``Hi × Wi`` bool, True = seen): field of
    view less the invalid mask (non-zero = invalid), and whether any
    invalid mask removed a pixel."""
    out, masked = [], False
    for cam, inv in zip(cameras, invalid):
        m = unproject_ok(cam)
        if inv is not None:
            if inv.shape != m.shape:
                raise ValueError(f"invalid mask of {inv.shape}, camera of {m.shape}")
            removed = m & (inv != 0)
            masked |= bool(removed.any())
            m &= ~removed
        out.append(m)
    return out, masked


def mask_footprints(table, mask):
    """NaN every entry of ``table`` (``… × 2`` float32) whose bilinear
    footprint leaves ``mask`` (True = seen), in place."""
    h, w = mask.shape
    u, v = table[..., 0], table[..., 1]
    valid = ~(np.isnan(u) | np.isnan(v))
    x0 = np.floor(np.where(valid, u, 0)).astype(np.int64)
    y0 = np.floor(np.where(valid, v, 0)).astype(np.int64)
    seen = np.ones(u.shape, bool)
    for dx in (0, 1):
        for dy in (0, 1):
            xx = np.clip(x0 + dx, 0, w - 1)
            yy = np.clip(y0 + dy, 0, h - 1)
            seen &= mask[yy, xx]
    table[valid & ~seen] = np.nan


def lookup_tables(cameras, min_depth, width, height, spheres, invalid=None):
    """The network's tables of a rig: ``4 × spheres × H × W × 2`` float32,
    ``spheres = N/2`` over ``[0, 1/min_depth]``; ``invalid``: per camera an
    invalid mask or ``None`` (or ``None`` for no masks)."""
    rays = grid_rays(width, height)
    inv_max = 1.0 / min_depth
    step = inv_max / (spheres - 1)
    if invalid is None:
        invalid = [None] * len(cameras)
    masks, masked = sweep_masks(cameras, invalid)
    out = np.empty((len(cameras), spheres, height, width, 2), np.float32)
    for k, cam in enumerate(cameras):
        r = rodrigues(cam.pose[:3])
        t = np.asarray(cam.pose[3:], np.float64)
        for i in range(spheres):
            inv = 0.0 + i * step
            p = (rays - t * inv) @ r  # R_rig_camᵀ·(ray − inv·t), row vectors
            u, v = project(cam, p)
            out[k, i, ..., 0] = u
            out[k, i, ..., 1] = v
        if masked:
            mask_footprints(out[k], masks[k])
    return out
