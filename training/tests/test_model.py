"""Parameter counts of the three sizes (the paper's 10.91 M / 0.68 M / 0.17 M)
and the shapes of a forward pass. Run: ``python -m unittest discover -s tests``
from ``training/``."""

import os
import sys
import tempfile
import unittest

import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from omnimvs.export import export_safetensors, weight_tensors  # noqa: E402
from omnimvs.model import PARAMETERS, OmniMVSNet, parameter_count  # noqa: E402


class ParameterCounts(unittest.TestCase):
    def test_counts_match_the_paper(self):
        for size, want in PARAMETERS.items():
            with self.subTest(size=size):
                self.assertEqual(parameter_count(OmniMVSNet(size)), want)

    def test_exported_tensors_hold_the_parameters(self):
        from safetensors import safe_open

        model = OmniMVSNet("tiny")
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "tiny.safetensors")
            export_safetensors(model, path)
            with safe_open(path, "pt") as f:
                names = list(f.keys())
                total = sum(
                    f.get_tensor(n).numel()
                    for n in names
                    if not n.endswith(("running_mean", "running_var"))
                )
        self.assertEqual(total, PARAMETERS["tiny"])
        self.assertEqual(sorted(names), sorted(weight_tensors(model)))


class Shapes(unittest.TestCase):
    def test_forward_shapes(self):
        torch.manual_seed(0)
        model = OmniMVSNet(2).eval()
        n, h, w = 32, 32, 64
        images = torch.rand(4, 1, 40, 48)
        tables = torch.rand(4, n // 2, h, w, 2) * 40
        tables[0, :, :4] = float("nan")
        stages = {}
        with torch.no_grad():
            index, conf = model(images, tables, stages)
        self.assertEqual(tuple(index.shape), (h, w))
        self.assertEqual(tuple(stages["features"].shape), (4, 2, 20, 24))
        self.assertEqual(tuple(stages["volume"].shape), (1, 8, n // 2, h // 2, w // 2))
        self.assertEqual(tuple(stages["level5"].shape), (1, 16, 1, 1, 2))
        self.assertEqual(tuple(stages["cost"].shape), (1, 1, n, h, w))
        self.assertTrue(bool(((index >= 0) & (index <= n - 1)).all()))
        self.assertTrue(bool(((conf >= 0) & (conf <= 1)).all()))


if __name__ == "__main__":
    unittest.main()
