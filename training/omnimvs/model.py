"""The OmniMVS+ / Small+ / Tiny+ networks (the OmniSLAM paper's depth nets).

Checked against the public OmniMVS code; the "+" change is the last unary
feature conv without BN/ReLU. Shapes (``CH`` = 32 / 8 / 4):

* unary features, per camera, on the grey fisheye image ``1 × Hi × Wi``:
  conv 5×5 stride 2 (1→CH), 5 residual blocks of two 3×3 convs, 3 dilated
  residual blocks (dilations 2, 3, 4), a 3×3 conv without BN/ReLU:
  ``CH × Hi/2 × Wi/2``. Every other conv has a bias, BN and ReLU; a block's
  residual is added before its second ReLU.
* spherical sweep: for each of the ``N/2`` inverse depths, bilinear samples
  of the camera's features through the sweep lookup table (image pixels
  ``(col, row)``, centres on integers, NaN = unseen) at the full output grid
  ``H × W``; feature pixel = image pixel / 2 (the stride-2 conv centres
  feature ``i`` on image pixel ``2i``), clamped into the feature map, an
  unseen entry samples 0. Then a 2D 3×3 stride-2 "transfer" conv (CH→CH, no
  BN/ReLU) on every sphere: ``CH × N/2 × H/2 × W/2`` per camera, the four
  cameras concatenated along channels (4CH).
* cost computation: a 3D fusion conv 4CH→2CH, one more 3×3×3 conv, an
  encoder of five levels (widths 2CH, 4CH, 4CH, 4CH, 8CH; levels 2–5 start
  with a stride-2 conv), each level's main path feeding the next level and a
  branch of two 3×3×3 convs (the level's skip; the coarsest branch feeds the
  decoder), four 3D deconvs (kernel 3, stride 2, padding 1, output padding 1)
  each adding its level's skip before the ReLU, and a last deconv 2CH→1
  without BN/ReLU: the cost ``N × H × W``.
* regression: ``p = softmax(−cost)`` over the ``N`` hypotheses, index
  ``Σ i·pᵢ``, confidence ``1 − H(p)/ln N``.

All convs are zero-padded ("same" size, or half the size at stride 2).
"""

import math

import torch
import torch.nn as nn
import torch.nn.functional as F

#: Channel width ``CH`` of each size.
SIZES = {"omnimvs": 32, "small": 8, "tiny": 4}

#: Parameters of each size (conv weights and biases, BN scale and shift).
PARAMETERS = {"omnimvs": 10_905_409, "small": 683_857, "tiny": 171_721}

#: BatchNorm's epsilon (PyTorch's default; the Rust fold uses the same).
BN_EPS = 1e-5

#: Dilations of the three dilated residual blocks.
DILATIONS = (2, 3, 4)


def channels_of(size):
    """``CH`` of a size name (``omnimvs``, ``small``, ``tiny``) or an int."""
    return SIZES[size] if isinstance(size, str) else int(size)


class ConvBnRelu2d(nn.Module):
    """3×3 (or k×k) 2D conv with bias, BN; ReLU applied by the caller."""

    def __init__(self, cin, cout, k=3, stride=1, dilation=1):
        super().__init__()
        pad = dilation * (k // 2)
        self.conv = nn.Conv2d(cin, cout, k, stride, pad, dilation, bias=True)
        self.bn = nn.BatchNorm2d(cout, eps=BN_EPS)

    def forward(self, x):
        return self.bn(self.conv(x))


class ResBlock2d(nn.Module):
    """Two 3×3 convs with BN and ReLU; the input added before the second ReLU."""

    def __init__(self, ch, dilation=1):
        super().__init__()
        self.conv_a = ConvBnRelu2d(ch, ch, dilation=dilation)
        self.conv_b = ConvBnRelu2d(ch, ch, dilation=dilation)

    def forward(self, x):
        return F.relu(self.conv_b(F.relu(self.conv_a(x))) + x)


class FeatureNet(nn.Module):
    """Unary features of one grey fisheye image: ``1 × Hi × Wi → CH × Hi/2 × Wi/2``."""

    def __init__(self, ch):
        super().__init__()
        self.conv1 = ConvBnRelu2d(1, ch, k=5, stride=2)
        self.res = nn.ModuleList([ResBlock2d(ch) for _ in range(5)])
        self.dilated = nn.ModuleList([ResBlock2d(ch, d) for d in DILATIONS])
        self.last = nn.Conv2d(ch, ch, 3, 1, 1, bias=True)

    def forward(self, x):
        x = F.relu(self.conv1(x))
        for b in self.res:
            x = b(x)
        for b in self.dilated:
            x = b(x)
        return self.last(x)


class ConvBn3d(nn.Module):
    """3×3×3 conv with bias and BN (stride 1 or 2, zero padding 1)."""

    def __init__(self, cin, cout, stride=1):
        super().__init__()
        self.conv = nn.Conv3d(cin, cout, 3, stride, 1, bias=True)
        self.bn = nn.BatchNorm3d(cout, eps=BN_EPS)

    def forward(self, x):
        return self.bn(self.conv(x))


class DeconvBn3d(nn.Module):
    """3D deconv, kernel 3, stride 2, padding 1, output padding 1, with BN."""

    def __init__(self, cin, cout):
        super().__init__()
        self.conv = nn.ConvTranspose3d(cin, cout, 3, 2, 1, output_padding=1, bias=True)
        self.bn = nn.BatchNorm3d(cout, eps=BN_EPS)

    def forward(self, x):
        return self.bn(self.conv(x))


class Branch3d(nn.Module):
    """Two 3×3×3 convs with BN and ReLU: a level's skip."""

    def __init__(self, ch):
        super().__init__()
        self.conv_a = ConvBn3d(ch, ch)
        self.conv_b = ConvBn3d(ch, ch)

    def forward(self, x):
        return F.relu(self.conv_b(F.relu(self.conv_a(x))))


class CostNet(nn.Module):
    """Cost computation: ``4CH × N/2 × H/2 × W/2 → 1 × N × H × W``."""

    def __init__(self, ch):
        super().__init__()
        widths = [2 * ch, 4 * ch, 4 * ch, 4 * ch, 8 * ch]
        self.fusion = ConvBn3d(4 * ch, 2 * ch)
        self.conv1 = ConvBn3d(2 * ch, 2 * ch)
        self.down = nn.ModuleList(
            [ConvBn3d(widths[i - 1], widths[i], stride=2) for i in range(1, 5)]
        )
        self.branch = nn.ModuleList([Branch3d(w) for w in widths])
        self.up = nn.ModuleList(
            [DeconvBn3d(widths[i + 1], widths[i]) for i in reversed(range(4))]
        )
        self.last = nn.ConvTranspose3d(2 * ch, 1, 3, 2, 1, output_padding=1, bias=True)

    def forward(self, volume, stages=None):
        def keep(name, t):
            if stages is not None:
                stages[name] = t
            return t

        x = keep("fusion", F.relu(self.fusion(volume)))
        x = keep("level1", F.relu(self.conv1(x)))
        skips = [keep("skip1", self.branch[0](x))]
        for i, down in enumerate(self.down):
            x = keep(f"level{i + 2}", F.relu(down(x)))
            skips.append(keep(f"skip{i + 2}", self.branch[i + 1](x)))
        y = skips[4]
        for j, up in enumerate(self.up):
            level = 4 - j
            y = keep(f"up{level}", F.relu(up(y) + skips[level - 1]))
        return keep("cost", self.last(y))


def sweep_features(features, tables):
    """Samples one camera's features through its lookup table.

    ``features``: ``CH × Hf × Wf``; ``tables``: ``S × H × W × 2`` image pixels
    ``(col, row)`` (NaN = unseen). Returns ``S × CH × H × W``.
    """
    ch, hf, wf = features.shape
    s, h, w, _ = tables.shape
    valid = torch.isfinite(tables).all(dim=-1)
    px = torch.nan_to_num(tables, nan=0.0)
    uf = torch.clamp(px[..., 0] * 0.5, 0.0, wf - 1.0)
    vf = torch.clamp(px[..., 1] * 0.5, 0.0, hf - 1.0)
    # align_corners=False: pixel x ↔ (2x + 1)/size − 1.
    grid = torch.stack([(2.0 * uf + 1.0) / wf - 1.0, (2.0 * vf + 1.0) / hf - 1.0], dim=-1)
    grid = grid.reshape(1, s * h, w, 2)
    out = F.grid_sample(
        features[None], grid, mode="bilinear", padding_mode="border", align_corners=False
    )
    out = out.reshape(ch, s, h, w) * valid[None].to(out.dtype)
    return out.permute(1, 0, 2, 3)


def regress(cost):
    """Soft-argmin of ``cost`` (``N × H × W``): index and entropy confidence."""
    n = cost.shape[0]
    logp = F.log_softmax(-cost, dim=0)
    p = logp.exp()
    ids = torch.arange(n, dtype=cost.dtype).reshape(n, 1, 1)
    index = (p * ids).sum(0)
    entropy = -(p * logp).sum(0)
    confidence = torch.clamp(1.0 - entropy / math.log(n), 0.0, 1.0)
    return index, confidence


class OmniMVSNet(nn.Module):
    """The whole network; ``size`` is ``omnimvs``/``small``/``tiny`` or a ``CH``."""

    def __init__(self, size="tiny"):
        super().__init__()
        self.ch = channels_of(size)
        self.feature = FeatureNet(self.ch)
        self.transfer = nn.Conv2d(self.ch, self.ch, 3, 2, 1, bias=True)
        self.cost = CostNet(self.ch)

    def forward(self, images, tables, stages=None):
        """``images``: ``4 × 1 × Hi × Wi`` grey in [0, 1] (grey level / 255);
        ``tables``: ``4 × N/2 × H × W × 2`` lookup tables. Returns the index
        and confidence maps (``H × W``); ``stages`` (a dict) receives every
        stage's output."""

        def keep(name, t):
            if stages is not None:
                stages[name] = t
            return t

        feats = keep("features", self.feature(images))
        volumes = []
        for k in range(feats.shape[0]):
            spheres = sweep_features(feats[k], tables[k])
            moved = self.transfer(spheres)  # S × CH × H/2 × W/2
            volumes.append(moved.permute(1, 0, 2, 3))
        volume = keep("volume", torch.cat(volumes, dim=0)[None])
        cost = self.cost(volume, stages)[0, 0]
        index, confidence = regress(cost)
        keep("index", index)
        keep("confidence", confidence)
        return index, confidence


def parameter_count(model):
    """Conv weights and biases and BN scale and shift (not BN's running stats)."""
    return sum(p.numel() for p in model.parameters())
