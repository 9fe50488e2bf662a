"""Shared, cached inputs of the calib tests: short simulated calibration sequences."""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from vdga.calib import BoardPoses, detect_sequence
from vdga.sim._calibration import CalibrationSequence, CalibrationSimConfig


@cache
def sequence(**kw) -> CalibrationSequence:
    """A simulated sequence (10 s unless given), cached across tests."""
    kw.setdefault("duration_s", 10.0)
    return CalibrationSequence(CalibrationSimConfig(**kw))


@cache
def detections(**kw):
    """Board detections in every rendered frame of :func:`sequence` (cached)."""
    seq = sequence(**kw)
    frames = ((s, seq.render(k)) for k, s in enumerate(seq.frame_stamp_ns))
    return detect_sequence(frames, seq.target)


def truth_poses(seq: CalibrationSequence, rot_noise_deg: float = 0.0, pos_noise_m: float = 0.0,
                seed: int = 0) -> BoardPoses:  # fmt: skip
    """Board poses of every frame from the simulator's truth, optionally with white noise."""
    from scipy.spatial.transform import Rotation

    rng = np.random.default_rng(seed)
    R, p = seq.pose_board_cam(seq.frame_t)
    if rot_noise_deg:
        R = R * Rotation.from_rotvec(rng.normal(0, np.radians(rot_noise_deg), (len(p), 3)))
    p = p + rng.normal(0, pos_noise_m, p.shape) if pos_noise_m else p
    R_cl = R.inv()
    n = len(p)
    return BoardPoses(seq.frame_stamp_ns, R_cl, -R_cl.apply(p), np.zeros(n), n, n)


@pytest.fixture(scope="session")
def normal_seq():
    return sequence(seed=2, duration_s=15.0)


@pytest.fixture(scope="session")
def normal_det():
    return detections(seed=2, duration_s=15.0)
