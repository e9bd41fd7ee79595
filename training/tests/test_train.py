"""The training step: a few steps on one tiny batch lower the loss, and a
step from a saved checkpoint is deterministic (the same weights after it,
bit for bit). Run from ``training/``: ``python -m unittest discover -s tests``."""

import argparse
import io
import os
import sys
import unittest

import numpy as np
import torch

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from omnimvs.model import OmniMVSNet  # noqa: E402
from train import (  # noqa: E402
    depth_error,
    epoch_order,
    index_of_inverse_depth,
    load_exported,
    step_generator,
    train_step,
)

N, H, W = 32, 32, 64
HI, WI = 40, 48


def batch():
    """Four random images, tables that look at the images' middle with a
    shift per sphere, and a smooth target index map."""
    g = torch.Generator().manual_seed(5)
    images = torch.rand(4, 1, HI, WI, generator=g)
    s = np.arange(N // 2, dtype=np.float32)
    x = np.linspace(4, WI - 5, W, dtype=np.float32)
    y = np.linspace(4, HI - 5, H, dtype=np.float32)
    t = np.zeros((4, N // 2, H, W, 2), np.float32)
    for k in range(4):
        t[k, ..., 0] = np.clip(x[None, None, :] + (k - 1.5) * 0.3 * s[:, None, None], 0, WI - 1)
        t[k, ..., 1] = y[None, :, None]
    t[0, :, :2] = np.nan
    target = torch.from_numpy(
        (N - 1) * (0.5 + 0.4 * np.sin(np.linspace(0, 3, W))[None, :] * np.ones((H, 1)))
    ).float()
    valid = torch.ones(H, W, dtype=torch.bool)
    valid[0] = False
    return images, t, target, valid


def args(**kw):
    a = dict(crop=(W, H), grid=[W, H, N], gain=0.2, offset=0.05, noise=0.02)
    a.update(kw)
    return argparse.Namespace(**a)


class TrainingStep(unittest.TestCase):
    def setUp(self):
        torch.set_num_threads(1)
        torch.use_deterministic_algorithms(True)

    def test_steps_on_one_batch_lower_the_loss(self):
        torch.manual_seed(0)
        model = OmniMVSNet(2)
        opt = torch.optim.Adam(model.parameters(), lr=1e-2)
        images, t, target, valid = batch()
        quiet = args(gain=0.0, offset=0.0, noise=0.0)
        losses = [
            train_step(model, opt, images, t, target, valid, step_generator(1, 0, i), quiet)
            for i in range(8)
        ]
        self.assertLess(losses[-1], 0.8 * losses[0], losses)

    def test_a_step_from_a_checkpoint_is_deterministic(self):
        torch.manual_seed(0)
        model = OmniMVSNet(2)
        opt = torch.optim.Adam(model.parameters(), lr=1e-3)
        images, t, target, valid = batch()
        a = args()
        train_step(model, opt, images, t, target, valid, step_generator(1, 0, 0), a)
        buf = io.BytesIO()
        torch.save({"model": model.state_dict(), "optimizer": opt.state_dict()}, buf)
        after = []
        for _ in range(2):
            buf.seek(0)
            ck = torch.load(buf, weights_only=False)
            m = OmniMVSNet(2)
            m.load_state_dict(ck["model"])
            o = torch.optim.Adam(m.parameters(), lr=1e-3)
            o.load_state_dict(ck["optimizer"])
            loss = train_step(m, o, images, t, target, valid, step_generator(1, 0, 1), a)
            after.append((loss, [p.detach().clone() for p in m.state_dict().values()]))
        self.assertEqual(after[0][0], after[1][0])
        for p, q in zip(after[0][1], after[1][1]):
            self.assertTrue(torch.equal(p, q))
        # And the step changed the weights: it is not a no-op.
        before = [p for p in ck["model"].values()]
        self.assertFalse(all(torch.equal(p, q) for p, q in zip(before, after[0][1])))

    def test_order_and_generators_follow_the_seed(self):
        self.assertEqual(epoch_order(3, 2, 10), epoch_order(3, 2, 10))
        self.assertNotEqual(epoch_order(3, 2, 10), epoch_order(3, 3, 10))
        a = torch.rand(3, generator=step_generator(1, 2, 3))
        b = torch.rand(3, generator=step_generator(1, 2, 3))
        self.assertTrue(torch.equal(a, b))


class InitWeights(unittest.TestCase):
    def test_exported_weights_load_back_and_others_are_refused(self):
        import tempfile

        from omnimvs.export import export_safetensors

        torch.manual_seed(3)
        a = OmniMVSNet(2)
        with torch.no_grad():
            for m in a.modules():
                if isinstance(m, torch.nn.BatchNorm3d):
                    m.running_mean.uniform_(-1, 1)  # not the defaults a fresh net has
        with tempfile.TemporaryDirectory() as d:
            path = os.path.join(d, "w.safetensors")
            export_safetensors(a.eval(), path)
            torch.manual_seed(4)
            b = OmniMVSNet(2)
            load_exported(b, path)
            for (k, x), y in zip(a.state_dict().items(), b.state_dict().values()):
                self.assertTrue(torch.equal(x, y), k)
            with self.assertRaises(SystemExit):
                load_exported(OmniMVSNet(4), path)  # another width: shapes differ


class DepthError(unittest.TestCase):
    def test_eq1_as_omnislam_eval_depth(self):
        # 100 hypotheses to 0.5 m: step 2/99 per index (host_sim's eval test).
        inv = np.array([[0.0, 10 * 2 / 99, np.nan, -1.0]], np.float32)
        idx, valid = index_of_inverse_depth(inv, 0.5, 100)
        self.assertEqual(valid.tolist(), [[True, True, False, False]])
        pred = torch.tensor([[2.0, 10.0, 5.0, 5.0]])
        s, e3, n = depth_error(pred, torch.from_numpy(idx), torch.from_numpy(valid), 100)
        self.assertEqual(n, 2)
        self.assertAlmostEqual(s / n, 1.0, places=4)
        self.assertEqual(e3, 0)
        # Beyond the closest sphere the index clamps to N − 1.
        idx, _ = index_of_inverse_depth(np.array([5.0], np.float32), 0.5, 100)
        self.assertEqual(float(idx[0]), 99.0)


if __name__ == "__main__":
    unittest.main()
