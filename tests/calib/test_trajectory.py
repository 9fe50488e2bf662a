"""The spline camera trajectory against the simulator's analytic motion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vdga._errors import CalibrationError
from vdga.calib import CameraTrajectory

from .conftest import sequence


def _analytic(seq, t, h=1e-4):
    R = lambda tt: seq.pose_board_cam(tt)[0]  # noqa: E731
    omega = (R(t - h).inv() * R(t + h)).as_rotvec() / (2 * h)
    p = lambda tt: seq.pose_board_cam(tt)[1]  # noqa: E731
    acc = (p(t + 1e-3) - 2 * p(t) + p(t - 1e-3)) / 1e-6
    return R(t), omega, acc


def test_derivatives_match_the_true_motion():
    seq = sequence(seed=4, duration_s=8.0)
    R, p = seq.pose_board_cam(seq.frame_t)
    traj = CameraTrajectory(seq.frame_t, R, p)
    t = np.linspace(1.2, 6.8, 400)
    m = traj.motion(t)
    R_true, w_true, a_true = _analytic(seq, t)
    # Smoothing splines (knots every 0.15 s) round the fastest turns a little.
    rot_err = np.degrees((m.R_board_cam.inv() * R_true).magnitude())
    assert np.median(rot_err) < 0.03 and rot_err.max() < 0.1
    # Angular velocity in the camera frame, to a few percent of the motion's size.
    assert np.sqrt(np.mean((m.omega_c_rad_s - w_true) ** 2)) < 0.03 * np.sqrt(np.mean(w_true**2))
    assert np.sqrt(np.mean((m.a_board_m_s2 - a_true) ** 2)) < 0.05 * np.sqrt(np.mean(a_true**2))


def test_smoothing_reduces_pose_noise():
    seq = sequence(seed=4, duration_s=8.0)
    rng = np.random.default_rng(0)
    R, p = seq.pose_board_cam(seq.frame_t)
    Rn = R * Rotation.from_rotvec(rng.normal(0, np.radians(0.1), (len(p), 3)))
    traj = CameraTrajectory(seq.frame_t, Rn, p + rng.normal(0, 1e-3, p.shape))
    m = traj.motion(seq.frame_t[40:-40])
    err = np.degrees((m.R_board_cam.inv() * R[40:-40]).magnitude())
    raw = np.degrees((Rn[40:-40].inv() * R[40:-40]).magnitude())
    assert np.median(err) < 0.5 * np.median(raw)
    pos = np.linalg.norm(m.p_board_m - p[40:-40], axis=1)
    assert np.median(pos) < 0.6 * 1.54e-3  # median norm of the 1 mm per-axis noise


def test_gaps_split_segments_and_queries_outside_fail():
    seq = sequence(seed=4, duration_s=8.0)
    keep = (seq.frame_t < 3.0) | (seq.frame_t > 3.5)
    R, p = seq.pose_board_cam(seq.frame_t[keep])
    traj = CameraTrajectory(seq.frame_t[keep], R, p)
    assert len(traj.segments) == 2
    seg = traj.segment_index(np.array([1.0, 3.2, 5.0]))
    assert seg.tolist() == [0, -1, 1]
    with pytest.raises(CalibrationError, match="outside"):
        traj.motion(np.array([3.2]))


def test_too_short_is_an_error():
    seq = sequence(seed=4, duration_s=8.0)
    R, p = seq.pose_board_cam(seq.frame_t[:20])
    with pytest.raises(CalibrationError, match="no stretch"):
        CameraTrajectory(seq.frame_t[:20], R, p)
    with pytest.raises(CalibrationError, match="increasing"):
        CameraTrajectory(seq.frame_t[:20][::-1], R, p)
