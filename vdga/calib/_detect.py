"""Checkerboard detection, intrinsics and per-frame board poses (OpenCV)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from vdga._errors import CalibrationError, InputError
from vdga._log import logger
from vdga.geometry import CheckerboardTarget, PinholeCamera

__all__ = [
    "BoardPoses",
    "calibrate_intrinsics",
    "detect_checkerboard",
    "estimate_board_poses",
]


def _to_uint8(image: np.ndarray) -> np.ndarray:
    """Grey image of any depth to uint8, stretching mono16 amplitudes by robust percentiles."""
    img = np.asarray(image)
    if img.ndim == 3:
        import cv2

        img = cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)
    if img.ndim != 2:
        raise InputError(f"an intensity image must be 2-D, got shape {img.shape}")
    if img.dtype == np.uint8:
        return img
    f = img.astype(np.float32)
    lo, hi = np.percentile(f[np.isfinite(f)], [1, 99]) if np.isfinite(f).any() else (0, 1)
    return np.clip((f - lo) * (255.0 / max(hi - lo, 1e-6)), 0, 255).astype(np.uint8)


def detect_checkerboard(
    image: np.ndarray, target: CheckerboardTarget, *, sb_fallback: bool = False
) -> np.ndarray | None:
    """Find the target's internal corners in one grey image, to sub-pixel accuracy.

    ``cv2.findChessboardCorners`` (adaptive threshold, fast check) then ``cornerSubPix`` with
    a window scaled to the imaged square size; ``findChessboardCornersSB`` is an optional
    fallback (more robust to blur, but ~10x slower on frames without a board).
    On a target with one odd and one even square count the order is made unique (the square
    between the first four corners is the dark one), so the board frame is the same in every
    view.

    Parameters
    ----------
    image : ndarray, shape (H, W), uint8 or uint16
    target : CheckerboardTarget
    sb_fallback : bool
        Try ``findChessboardCornersSB`` when the classic detector finds nothing.

    Returns
    -------
    ndarray, shape (rows*cols, 2), float64, or None
        Pixel coordinates, row-major as :meth:`CheckerboardTarget.corners_m`; None when the
        whole board is not found.
    """
    import cv2

    gray = _to_uint8(image)
    size = target.pattern_size
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    found, corners = cv2.findChessboardCorners(gray, size, flags=flags)
    if not found:
        # The fast check misses small boards (squares of ~10 px at 224x171); on a 2x
        # upsampled image it passes, and it keeps frames without a board cheap (the full
        # search alone takes ~50x longer on those).
        up = cv2.resize(gray, None, fx=2.0, fy=2.0, interpolation=cv2.INTER_LINEAR)
        found, corners = cv2.findChessboardCorners(up, size, flags=flags)
        if found:
            corners = (corners + 0.5) / 2.0 - 0.5  # pixel centres of the upsampled image
    if found:
        pts = corners.reshape(-1, 2).astype(np.float32)
        grid = pts.reshape(target.rows, target.cols, 2)
        spacing = min(
            np.linalg.norm(np.diff(grid, axis=0), axis=2).min(),
            np.linalg.norm(np.diff(grid, axis=1), axis=2).min(),
        )
        # Half-window about a third of a square: big enough to average noise, small enough
        # not to reach the neighbouring corners.
        win = int(np.clip(spacing * 0.35, 2, 11))
        crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 40, 0.005)
        pts = cv2.cornerSubPix(gray, pts.reshape(-1, 1, 2), (win, win), (-1, -1), crit)
        pts = pts.reshape(-1, 2).astype(np.float64)
    elif sb_fallback:
        found, corners = cv2.findChessboardCornersSB(gray, size, flags=cv2.CALIB_CB_NORMALIZE_IMAGE)
        if not found:
            return None
        pts = corners.reshape(-1, 2).astype(np.float64)
    else:
        return None
    return _canonical_order(gray, pts, target)


def _canonical_order(gray: np.ndarray, pts: np.ndarray, target: CheckerboardTarget) -> np.ndarray:
    # OpenCV may return the grid starting from either end (a 180-degree turn of the board).
    # With an odd x even square count the two end squares differ in colour; take the order
    # whose first square is dark so the board frame does not flip between views.
    if (target.cols + target.rows) % 2 == 0:
        return pts
    grid = pts.reshape(target.rows, target.cols, 2)
    first = grid[:2, :2].reshape(-1, 2).mean(axis=0)
    last = grid[-2:, -2:].reshape(-1, 2).mean(axis=0)

    def sample(p: np.ndarray) -> float:
        u, v = np.clip(np.round(p).astype(int), 0, [gray.shape[1] - 1, gray.shape[0] - 1])
        return float(gray[max(v - 1, 0) : v + 2, max(u - 1, 0) : u + 2].mean())

    if sample(first) > sample(last):
        return pts[::-1].copy()
    return pts


def calibrate_intrinsics(
    corners_px: list[np.ndarray],
    target: CheckerboardTarget,
    width: int,
    height: int,
    *,
    max_views: int = 40,
) -> tuple[PinholeCamera, float]:
    """Intrinsics (pinhole + radtan k1, k2, p1, p2) from board views by ``cv2.calibrateCamera``.

    Parameters
    ----------
    corners_px : list of ndarray, each (rows*cols, 2)
        Detected corners per view, pixels.
    target : CheckerboardTarget
    width, height : int
        Image size, pixels.
    max_views : int
        At most this many views, evenly spread over the list, are used (calibrateCamera's cost
        grows with the views; neighbouring frames add little).

    Returns
    -------
    camera : PinholeCamera
    rms_px : float
        RMS reprojection error of the calibration, pixels.
    """
    import cv2

    if len(corners_px) < 3:
        raise CalibrationError(
            f"intrinsic calibration needs at least 3 board views, got {len(corners_px)}"
        )
    idx = np.unique(
        np.linspace(0, len(corners_px) - 1, min(max_views, len(corners_px))).astype(int)
    )
    obj = target.corners_m().astype(np.float32)
    objpoints = [obj] * len(idx)
    imgpoints = [np.asarray(corners_px[i], np.float32).reshape(-1, 1, 2) for i in idx]
    try:
        rms, K, dist, _, _ = cv2.calibrateCamera(
            objpoints, imgpoints, (int(width), int(height)), None, None, flags=cv2.CALIB_FIX_K3
        )
    except cv2.error as exc:
        raise CalibrationError(
            f"cv2.calibrateCamera failed on {len(idx)} views: {exc.msg}"
        ) from None
    if not np.all(np.isfinite(K)) or K[0, 0] <= 0:
        raise CalibrationError("cv2.calibrateCamera returned no usable intrinsics")
    d = (*tuple(float(x) for x in dist.ravel()[:4]), 0.0)
    return PinholeCamera.from_K(width, height, K, d), float(rms)


@dataclass(frozen=True)
class BoardPoses:
    """Board poses of the accepted views of a sequence.

    Attributes
    ----------
    stamp_ns : ndarray, shape (N,), int64
        Camera stamps of the views.
    R_cam_board : Rotation, length N
        Rotation of board-frame vectors into the camera frame C.
    t_cam_board_m : ndarray, shape (N, 3)
        Board origin (first internal corner) in frame C, metres.
    reprojection_px : ndarray, shape (N,)
        RMS reprojection error of each view's pose, pixels.
    n_views : int
        Views examined (with or without a board).
    n_detected : int
        Views in which the board was found (before rejection).
    """

    stamp_ns: np.ndarray
    R_cam_board: Rotation
    t_cam_board_m: np.ndarray
    reprojection_px: np.ndarray
    n_views: int
    n_detected: int

    def __len__(self) -> int:
        return int(self.stamp_ns.size)

    @property
    def R_board_cam(self) -> Rotation:
        """Camera orientation in the board frame (C vectors into board frame L)."""
        return self.R_cam_board.inv()

    @property
    def p_board_cam_m(self) -> np.ndarray:
        """Camera centre in the board frame, metres, shape (N, 3)."""
        return -self.R_board_cam.apply(self.t_cam_board_m)


def estimate_board_poses(
    stamp_ns: np.ndarray,
    corners_px: list[np.ndarray],
    camera: PinholeCamera,
    target: CheckerboardTarget,
    *,
    n_views: int | None = None,
    max_reprojection_px: float = 1.0,
    outlier_mad: float = 6.0,
    max_jump_deg: float | None = 30.0,
) -> BoardPoses:
    """Board pose of every detection (``solvePnP``: IPPE, then Levenberg-Marquardt refinement).

    Detections are rejected when the pose's RMS reprojection error exceeds
    ``max_reprojection_px`` or the median by more than ``outlier_mad`` robust standard
    deviations, when the board is behind the camera, or when the pose of a frame of a video
    jumps by more than ``max_jump_deg`` from both of its neighbours (a wrongly ordered grid).

    Parameters
    ----------
    stamp_ns : ndarray, shape (N,), int64
        Camera stamps of the detections.
    corners_px : list of N ndarray, each (rows*cols, 2)
    camera : PinholeCamera
    target : CheckerboardTarget
    n_views : int, optional
        Views examined in total (for the statistics), default N.
    max_reprojection_px, outlier_mad : float
        Rejection thresholds (see :class:`CalibrationConfig`).
    max_jump_deg : float or None
        Rejection of isolated pose jumps between consecutive frames; None for views that are
        not a video (e.g. still calibration photos).

    Returns
    -------
    BoardPoses
    """
    import cv2

    stamp_ns = np.asarray(stamp_ns, dtype=np.int64)
    if stamp_ns.size != len(corners_px):
        raise InputError("stamp_ns and corners_px must have the same length")
    n_det = len(corners_px)
    obj = target.corners_m()
    K, dist = camera.K, camera.dist_array
    rvecs = np.zeros((n_det, 3))
    tvecs = np.zeros((n_det, 3))
    rms = np.full(n_det, np.inf)
    for i, c in enumerate(corners_px):
        img = np.asarray(c, np.float64).reshape(-1, 1, 2)
        try:
            ok, rv, tv = cv2.solvePnP(obj, img, K, dist, flags=cv2.SOLVEPNP_IPPE)
            if not ok:
                continue
            rv, tv = cv2.solvePnPRefineLM(obj, img, K, dist, rv, tv)
        except cv2.error:
            continue  # degenerate corners (e.g. collinear): not a usable view
        proj, _ = cv2.projectPoints(obj, rv, tv, K, dist)
        rms[i] = float(np.sqrt(np.mean(np.sum((proj - img) ** 2, axis=2))))
        rvecs[i], tvecs[i] = rv.ravel(), tv.ravel()
    keep = np.isfinite(rms) & (rms <= max_reprojection_px) & (tvecs[:, 2] > 0)
    if keep.sum() >= 5:
        med = np.median(rms[keep])
        mad = 1.4826 * np.median(np.abs(rms[keep] - med)) + 1e-3
        keep &= rms <= med + outlier_mad * mad
    # A grid read in the wrong order gives a pose far from both neighbours in time.
    idx = np.flatnonzero(keep)
    if max_jump_deg is not None and idx.size >= 3:
        R = Rotation.from_rotvec(rvecs[idx])
        step = np.degrees((R[1:] * R[:-1].inv()).magnitude())
        jump_prev = np.r_[0.0, step]
        jump_next = np.r_[step, 0.0]
        bad = (jump_prev > max_jump_deg) & (jump_next > max_jump_deg)
        keep[idx[bad]] = False
    n_rej = int(n_det - keep.sum())
    if n_rej:
        logger.info("rejected %d of %d board detections", n_rej, n_det)
    return BoardPoses(
        stamp_ns=stamp_ns[keep],
        R_cam_board=Rotation.from_rotvec(rvecs[keep]),
        t_cam_board_m=tvecs[keep],
        reprojection_px=rms[keep],
        n_views=int(n_views if n_views is not None else n_det),
        n_detected=n_det,
    )
