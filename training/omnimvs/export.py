"""Export of a network's weights to safetensors, the format the Rust side reads.

Tensor names are the PyTorch ``state_dict`` names (for instance
``feature.conv1.conv.weight``, ``cost.up.0.bn.running_var``) without BN's
``num_batches_tracked``; all tensors are float32 in PyTorch's layouts (conv
``out × in × k…``, deconv ``in × out × k…``). The metadata names the format
and the channel width.
"""

import torch
from safetensors.torch import save_file

FORMAT = "omnislam-depth-net"


def weight_tensors(model):
    """The tensors the Rust side loads: name → contiguous float32 tensor."""
    out = {}
    for name, t in model.state_dict().items():
        if name.endswith("num_batches_tracked"):
            continue
        out[name] = t.detach().to(torch.float32).contiguous()
    return out


def export_safetensors(model, path):
    """Writes ``model``'s weights to ``path`` (safetensors)."""
    meta = {"format": FORMAT, "channels": str(model.ch), "bn_eps": "1e-5"}
    save_file(weight_tensors(model), str(path), metadata=meta)


if __name__ == "__main__":
    import argparse

    from .model import OmniMVSNet

    ap = argparse.ArgumentParser(
        description="export a training checkpoint's weights (or random ones)"
    )
    ap.add_argument("--size", default="tiny", help="omnimvs | small | tiny | CH")
    ap.add_argument("--seed", type=int, default=0, help="of random weights")
    ap.add_argument(
        "--checkpoint",
        help="a train.py checkpoint.pt or best.pt (its `model`); default: random weights",
    )
    ap.add_argument("out")
    a = ap.parse_args()
    torch.manual_seed(a.seed)
    model = OmniMVSNet(a.size)
    if a.checkpoint:
        model.load_state_dict(torch.load(a.checkpoint, weights_only=False)["model"])
    export_safetensors(model.eval(), a.out)
