"""Checkerboard detection, board poses and intrinsics (simulated and real images)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from vdga._errors import CalibrationError, InputError
from vdga.calib import calibrate_intrinsics, detect_checkerboard, estimate_board_poses
from vdga.geometry import CheckerboardTarget

from .conftest import sequence

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


def _true_corners(seq, k):
    R, p = seq.pose_board_cam(seq.frame_t[k : k + 1])
    pc = R.inv().apply(seq.target.corners_m() - p[0])
    return seq.camera.project(pc)


def test_detects_rendered_board_to_subpixel(normal_seq):
    for k in (60, 150, 240):
        corners = detect_checkerboard(normal_seq.render(k), normal_seq.target)
        assert corners is not None and corners.shape == (30, 2)
        err = np.linalg.norm(corners - _true_corners(normal_seq, k), axis=1)
        assert np.median(err) < 0.15, err
        assert err.max() < 0.5


def test_order_is_canonical_under_a_half_turn(normal_seq):
    # Rotating the image 180 degrees must not flip the board frame: the same physical
    # corner comes first.
    img = normal_seq.render(150)
    h, w = img.shape
    a = detect_checkerboard(img, normal_seq.target)
    b = detect_checkerboard(img[::-1, ::-1].copy(), normal_seq.target)
    b_back = np.c_[w - 1 - b[:, 0], h - 1 - b[:, 1]]
    assert np.abs(a - b_back).max() < 0.3


def test_no_board_gives_none():
    seq = sequence(seed=2, board_in_view=False)
    assert detect_checkerboard(seq.render(100), seq.target) is None
    assert detect_checkerboard(np.zeros((171, 224), np.uint8), seq.target) is None


def test_mono16_input_is_accepted(normal_seq):
    img16 = normal_seq.render(150).astype(np.uint16) * 40
    assert detect_checkerboard(img16, normal_seq.target) is not None
    with pytest.raises(InputError, match="2-D"):
        detect_checkerboard(np.zeros(10, np.uint8), normal_seq.target)


def test_board_poses_match_truth(normal_seq, normal_det):
    poses = estimate_board_poses(
        normal_det.stamp_ns, normal_det.corners_px, normal_seq.camera, normal_seq.target
    )
    assert len(poses) >= 0.95 * len(normal_seq.frame_t)
    assert np.median(poses.reprojection_px) < 0.15
    idx = np.searchsorted(normal_seq.frame_stamp_ns, poses.stamp_ns)
    R, p = normal_seq.pose_board_cam(normal_seq.frame_t[idx])
    rot_err = np.degrees((R.inv() * poses.R_board_cam).magnitude())
    pos_err = np.linalg.norm(poses.p_board_cam_m - p, axis=1)
    assert np.median(rot_err) < 0.2 and np.median(pos_err) < 2e-3


def test_bad_detection_is_rejected(normal_seq, normal_det):
    corners = [c.copy() for c in normal_det.corners_px[:40]]
    corners[10][5] += 4.0  # one corner 4 px off: a bad detection
    corners[20] = corners[20][::-1].copy()  # grid read from the other end: a 180 deg jump
    poses = estimate_board_poses(
        normal_det.stamp_ns[:40], corners, normal_seq.camera, normal_seq.target
    )
    kept = set(poses.stamp_ns.tolist())
    assert normal_det.stamp_ns[10] not in kept
    assert normal_det.stamp_ns[20] not in kept
    assert len(poses) >= 36  # the two bad ones, perhaps one marginal view


def test_intrinsics_from_simulated_views(normal_seq, normal_det):
    cam, rms = calibrate_intrinsics(normal_det.corners_px, normal_seq.target, 224, 171)
    true = normal_seq.camera
    assert rms < 0.15
    assert abs(cam.fx / true.fx - 1) < 0.01 and abs(cam.fy / true.fy - 1) < 0.01
    assert abs(cam.cx - true.cx) < 1.5 and abs(cam.cy - true.cy) < 1.5
    assert abs(cam.dist[0] - true.dist[0]) < 0.03


def test_intrinsics_need_views():
    with pytest.raises(CalibrationError, match="at least 3"):
        calibrate_intrinsics([np.zeros((30, 2))], CheckerboardTarget(), 224, 171)


def test_bouguet_real_images_detection_and_intrinsics():
    folder = DATA / "bouguet_left"
    if not folder.is_dir():
        pytest.skip("shared data bouguet_left absent")
    from vdga.datasets import load_bouguet_left

    bou = load_bouguet_left(DATA)
    target = bou.target  # 9 x 6 inner corners, 30 mm
    corners = []
    for name, img in zip(bou.names, bou.images, strict=True):
        c = detect_checkerboard(img, target)
        assert c is not None, name
        corners.append(c)
    assert len(corners) == 13
    cam, rms = calibrate_intrinsics(corners, target, 640, 480)
    # Published (Bouguet, stereo example): f 533.5, cc (341.6, 235.2), k1 -0.288.
    assert rms < 0.5
    assert abs(cam.fx / 533.5 - 1) < 0.01 and abs(cam.fy / 533.5 - 1) < 0.01
    assert abs(cam.cx - 341.6) < 2.0 and abs(cam.cy - 235.2) < 2.0
    assert abs(cam.dist[0] - (-0.288)) < 0.02
    # Board planes against Bouguet's per-image poses (reference.json): normal direction and
    # camera-to-plane distance (his board axes differ from OpenCV's corner order).
    poses = estimate_board_poses(np.arange(13), corners, cam, target, max_jump_deg=None)
    assert len(poses) == 13
    n_ours = poses.R_cam_board.as_matrix()[:, :, 2]
    d_ours = np.abs(np.sum(n_ours * poses.t_cam_board_m, axis=1))
    for i, (name, k) in enumerate(zip(bou.names, bou.bouguet_index, strict=True)):
        T = bou.T_cam_board_mm[k]  # left15.jpg is his image 14
        n_ref = T[:3, 2]
        angle = np.degrees(np.arccos(min(abs(n_ref @ n_ours[i]), 1.0)))
        d_ref = abs(n_ref @ T[:3, 3]) / 1000.0
        assert angle < 1.0, (name, angle)
        assert abs(d_ours[i] / d_ref - 1) < 0.025, (name, d_ours[i], d_ref)


def test_sb_fallback_on_a_blurred_board(normal_seq):
    import cv2

    img = cv2.GaussianBlur(normal_seq.render(150), (0, 0), 1.5)
    c = detect_checkerboard(img, normal_seq.target, sb_fallback=True)
    assert c is not None
    assert np.median(np.linalg.norm(c - _true_corners(normal_seq, 150), axis=1)) < 0.3
    assert detect_checkerboard(np.full((171, 224), 90, np.uint8), normal_seq.target,
                               sb_fallback=True) is None  # fmt: skip
