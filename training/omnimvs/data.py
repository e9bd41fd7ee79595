"""Readers of the simulator's datasets (the OmniMVS layout ``omnislam sim``
writes), without dependencies beyond numpy: the rig config (``config.yaml``
as omnislam writes it), 8-bit grey PNGs (cameras, invalid masks) and the
32-bit float TIFFs of the ground truth (``omnidepth_gt_640/NNNNN.tiff``,
inverse depth in 1/m on the 640 × 160 grid).

Decoded frames are cached as ``.npy`` beside nothing: in a cache folder the
caller names (outside the repository), so a dataset is decoded once.
"""

import os
import re
import struct
import zlib
from dataclasses import dataclass, field

import numpy as np


@dataclass
class OcamCamera:
    """One OCamCalib camera of a rig, as the OmniMVS config stores it.

    ``poly`` / ``inv_poly`` are the coefficients in increasing degree
    (without the files' leading count), ``center`` is ``(row, col)`` in
    pixels, ``affine`` ``(c, d, e)``, ``size`` ``(width, height)``,
    ``max_fov`` radians, ``pose`` cam→rig ``(axis-angle rad, translation m)``.
    """

    poly: list
    inv_poly: list
    center: tuple
    affine: tuple
    size: tuple
    max_fov: float
    pose: tuple
    cam_id: int = 0
    invalid_mask: str = ""


@dataclass
class RigConfig:
    """A dataset's rig: four cameras, the sweep's closest depth (m), the
    image name pattern and the frame numbers."""

    cameras: list
    min_depth: float
    img_fmt: str
    frames: list = field(default_factory=list)


def _floats(text):
    return [float(v) for v in re.findall(r"[-+]?[0-9.]+(?:[eE][-+]?[0-9]+)?", text)]


def _value(line):
    v = line.split(":", 1)[1]
    v = re.sub(r"#.*$", "", v) if '"' not in v else v.split('"')[1]
    return v.strip()


def read_config(path):
    """Parses the ``config.yaml`` of a dataset written by ``omnislam sim``
    (the subset of YAML it writes: one ``key: value`` a line, flow lists)."""
    cams, cur = [], None
    top = {}
    for raw in open(path, encoding="utf-8"):
        line = raw.rstrip("\n")
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        if s.startswith("- cam_id:"):
            cur = {"cam_id": s.split(":", 1)[1]}
            cams.append(cur)
            continue
        if ":" not in s:
            continue
        key = s.split(":", 1)[0].strip()
        if cur is not None and line.startswith("    "):
            cur[key] = line.split(":", 1)[1]
        else:
            top[key] = line
    def listed(text):
        return _floats(re.sub(r"#.*$", "", text))
    out = []
    for c in cams:
        poly = listed(c["poly"])
        inv = listed(c["inv_poly"])
        h, w = listed(c["image_size"])
        out.append(
            OcamCamera(
                poly=poly[1 : 1 + int(poly[0])],
                inv_poly=inv[1 : 1 + int(inv[0])],
                center=tuple(listed(c["center"])),
                affine=tuple(listed(c["affine"])),
                size=(int(w), int(h)),
                max_fov=np.deg2rad(listed(c["max_fov"])[0]),
                pose=tuple(listed(c["pose"])),
                cam_id=int(_floats(c["cam_id"])[0]),
                invalid_mask=c["invalid_mask"].split('"')[1] if "invalid_mask" in c else "",
            )
        )
    start = int(_floats(top["start"].split(":", 1)[1])[0])
    end = int(_floats(top["end"].split(":", 1)[1])[0])
    step = int(_floats(top["step"].split(":", 1)[1])[0])
    return RigConfig(
        cameras=out,
        min_depth=_floats(re.sub(r"#.*$", "", top["omnimvs_sweep_min_depth"].split(":", 1)[1]))[0],
        img_fmt=_value(top["img_fmt"]),
        frames=list(range(start, end + 1, step)),
    )


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def read_png_grey(path):
    """An 8-bit grey (or RGB/RGBA, converted to its first channel) PNG,
    not interlaced, as a ``height × width`` uint8 array."""
    data = open(path, "rb").read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError(f"{path}: not a PNG")
    pos, idat, hdr = 8, [], None
    while pos < len(data):
        (n,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + n]
        if kind == b"IHDR":
            hdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        pos += 12 + n
    w, h, depth, colour, _, _, interlace = hdr
    channels = {0: 1, 2: 3, 4: 2, 6: 4}.get(colour)
    if depth != 8 or channels is None or interlace:
        raise ValueError(f"{path}: only 8-bit, non-interlaced grey/RGB(A) PNGs are read")
    bpp = channels
    stride = w * bpp
    raw = np.frombuffer(zlib.decompress(b"".join(idat)), np.uint8).reshape(h, stride + 1)
    out = np.zeros((h, stride), np.uint8)
    prev = np.zeros(stride, np.uint8)
    for y in range(h):
        f, line = raw[y, 0], raw[y, 1:]
        if f == 0:
            row = line.copy()
        elif f == 2:
            row = line + prev
        elif f == 1:
            # Sub: a running sum per byte lane, modulo 256.
            row = np.empty(stride, np.uint8)
            for k in range(bpp):
                row[k::bpp] = np.cumsum(line[k::bpp], dtype=np.uint64).astype(np.uint8)
        else:
            row = np.empty(stride, np.uint8)
            li, pr = line.astype(np.int32), prev.astype(np.int32)
            for x in range(stride):
                a = int(row[x - bpp]) if x >= bpp else 0
                c = int(pr[x - bpp]) if x >= bpp else 0
                if f == 3:
                    row[x] = (li[x] + ((a + pr[x]) >> 1)) & 255
                elif f == 4:
                    row[x] = (li[x] + _paeth(a, int(pr[x]), c)) & 255
                else:
                    raise ValueError(f"{path}: bad PNG filter {f}")
        out[y] = row
        prev = row
    return out[:, ::bpp].copy()


def read_tiff_f32(path):
    """A single-channel 32-bit float TIFF (uncompressed, strips) as a
    ``height × width`` float32 array."""
    data = open(path, "rb").read()
    order = {b"II": "<", b"MM": ">"}[data[:2]]
    (ifd,) = struct.unpack(order + "I", data[4:8])
    (count,) = struct.unpack(order + "H", data[ifd : ifd + 2])
    tags = {}
    for i in range(count):
        e = data[ifd + 2 + 12 * i : ifd + 14 + 12 * i]
        tag, typ, n = struct.unpack(order + "HHI", e[:8])
        size = {3: 2, 4: 4}.get(typ, 4)
        fmt = {3: "H", 4: "I"}.get(typ, "I")
        if n * size <= 4:
            vals = struct.unpack(order + fmt * n, e[8 : 8 + n * size])
        else:
            (off,) = struct.unpack(order + "I", e[8:12])
            vals = struct.unpack(order + fmt * n, data[off : off + n * size])
        tags[tag] = vals
    w, h = tags[256][0], tags[257][0]
    if tags.get(258, (32,))[0] != 32 or tags.get(339, (3,))[0] != 3 or tags.get(259, (1,))[0] != 1:
        raise ValueError(f"{path}: not an uncompressed 32-bit float TIFF")
    buf = b"".join(data[o : o + c] for o, c in zip(tags[273], tags[279]))
    return np.frombuffer(buf, order + "f4", count=w * h).reshape(h, w).astype(np.float32)


class Dataset:
    """One simulated dataset folder: its rig, frames, images, masks and
    ground truth (inverse depth, 1/m, NaN or < 0 = no ground truth)."""

    def __init__(self, root):
        self.root = root
        self.config = read_config(os.path.join(root, "config.yaml"))
        self.frames = [
            f
            for f in self.config.frames
            if os.path.exists(os.path.join(root, "omnidepth_gt_640", f"{f:05d}.tiff"))
        ]

    def image_path(self, camera, frame):
        """The path of camera ``camera``'s (0-based) image of ``frame``."""
        name = self.config.img_fmt % (self.config.cameras[camera].cam_id, frame)
        return os.path.join(self.root, name)

    def images(self, frame):
        """The four grey images of ``frame``: ``4 × Hi × Wi`` uint8."""
        return np.stack([read_png_grey(self.image_path(k, frame)) for k in range(4)])

    def invalid_masks(self):
        """Per camera the invalid mask (non-zero = invalid) or ``None``."""
        out = []
        for c in self.config.cameras:
            p = os.path.join(self.root, c.invalid_mask) if c.invalid_mask else ""
            out.append(read_png_grey(p) if p and os.path.exists(p) else None)
        return out

    def ground_truth(self, frame):
        """Inverse depth (1/m) on the 640 × 160 grid, float32."""
        return read_tiff_f32(os.path.join(self.root, "omnidepth_gt_640", f"{frame:05d}.tiff"))
