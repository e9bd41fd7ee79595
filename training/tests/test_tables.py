"""The training code's lookup tables (``omnimvs/tables.py``) against the
tables the Rust network path builds, dumped by
``omnislam depth --method tiny --width 64 --height 32 --ndepth 8
--dump-tables fixtures/tables/tables_64x32x4.safetensors`` on a dataset of
``omnislam sim``'s built-in rig (its ``config.yaml`` and invalid masks are
committed beside the dump). The unseen entries must agree exactly and the
pixels to 1e-3 px. Also the readers: the masks are PNGs, decoded here."""

import os
import sys
import unittest

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from omnimvs.data import read_config, read_png_grey  # noqa: E402
from omnimvs.tables import lookup_tables  # noqa: E402

FIXTURE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "fixtures", "tables")


class TablesMatchRust(unittest.TestCase):
    def test_tables_match_the_rust_dump(self):
        from safetensors.numpy import load_file

        rust = load_file(os.path.join(FIXTURE, "tables_64x32x4.safetensors"))["tables"]
        cfg = read_config(os.path.join(FIXTURE, "config.yaml"))
        masks = [read_png_grey(os.path.join(FIXTURE, c.invalid_mask)) for c in cfg.cameras]
        ours = lookup_tables(cfg.cameras, cfg.min_depth, 64, 32, 4, masks)
        self.assertEqual(ours.shape, rust.shape)
        unseen = np.isnan(rust)
        # Both unseen and seen entries are present, and they agree.
        self.assertTrue(0.2 < unseen.mean() < 0.8, unseen.mean())
        np.testing.assert_array_equal(np.isnan(ours), unseen)
        self.assertLess(float(np.abs(ours[~unseen] - rust[~unseen]).max()), 1e-3)

    def test_an_invalid_mask_unsees_its_footprints(self):
        cfg = read_config(os.path.join(FIXTURE, "config.yaml"))
        masks = [read_png_grey(os.path.join(FIXTURE, c.invalid_mask)) for c in cfg.cameras]
        self.assertEqual(masks[0].shape, (768, 800))
        self.assertEqual(set(np.unique(masks[0]).tolist()) - {0, 255}, set())
        # Camera 1's columns < 400 invalid: a seen entry's footprint
        # (floor(u), floor(u) + 1) lies at columns >= 400.
        half = masks[0].copy()
        half[:, :400] = 255
        plain = lookup_tables(cfg.cameras, cfg.min_depth, 64, 32, 4, masks)
        cut = lookup_tables(cfg.cameras, cfg.min_depth, 64, 32, 4, [half] + masks[1:])
        self.assertLess(float(np.nanmin(plain[0, ..., 0])), 399.0)
        self.assertGreaterEqual(float(np.nanmin(cut[0, ..., 0])), 400.0)
        # (Once any pixel is removed, every camera's footprints are checked,
        # as in host_sim: the other cameras may lose entries, never gain.)
        self.assertTrue(bool((np.isnan(cut[1:]) >= np.isnan(plain[1:])).all()))


if __name__ == "__main__":
    unittest.main()
