"""PyTorch reference of the OmniMVS+ / Small+ / Tiny+ depth networks.

The Rust inference (`core::nn`, the host's network runner) must reproduce
this model's output for any weights of the right shapes; the fixture in
`training/fixtures/` holds it for the Rust tests.
"""

from .model import OmniMVSNet, SIZES, channels_of

__all__ = ["OmniMVSNet", "SIZES", "channels_of"]
