"""Block-by-block helpers of the pipeline give what the whole-series computation gives."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from vdga.geometry import interpolate_orientation
from vdga.geometry._correction import _interp_window


def test_slerp_on_a_window_equals_slerp_on_the_whole_series():
    rng = np.random.default_rng(5)
    t = np.cumsum(rng.integers(8_000_000, 12_000_000, 3000)).astype(np.int64)
    q = Rotation.from_rotvec(np.cumsum(0.02 * rng.standard_normal((t.size, 3)), axis=0)).as_quat()
    whole_q = np.sort(rng.integers(t[0] - 50_000_000, t[-1] + 50_000_000, 2000))
    whole = interpolate_orientation(t, q, whole_q)
    for sl in (slice(0, 1), slice(0, 700), slice(700, 1400), slice(1400, None)):
        got = _interp_window(interpolate_orientation, t, q, whole_q[sl])
        assert np.degrees((got * whole[sl].inv()).magnitude()).max() < 1e-9
    at_samples = t[100:105]  # queries exactly at IMU stamps
    got = _interp_window(interpolate_orientation, t, q, at_samples)
    want = interpolate_orientation(t, q, at_samples)
    assert np.degrees((got * want.inv()).magnitude()).max() < 1e-9
