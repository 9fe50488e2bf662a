"""The self-trained phase model's training rows are thinned evenly above a cap."""

from __future__ import annotations

import numpy as np

from vdga.pipeline._phase_model import thin_rows


def test_thin_rows_keeps_small_masks_and_thins_large_ones_evenly():
    rng = np.random.default_rng(1)
    small = rng.random(1000) < 0.6
    same, k = thin_rows(small, max_rows=1000)
    assert k == 1 and same is small
    big = np.zeros(50_000, bool)
    big[5_000:45_000] = True  # 40,000 contiguous training rows
    out, k = thin_rows(big, max_rows=15_000)
    assert k == 3
    idx = np.flatnonzero(out)
    assert idx.size <= 15_000 and idx.size == 13_334
    assert out[big].sum() == idx.size and not out[~big].any()  # only training rows kept
    np.testing.assert_array_equal(np.diff(idx), 3)  # evenly: every 3rd row
