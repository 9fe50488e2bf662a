"""Orientation interpolation and the camera's world orientation through the IMU and mount."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from vdga._errors import InputError
from vdga.conventions import NS_PER_S
from vdga.geometry._mount import MountCalibration

__all__ = [
    "DEFAULT_MAX_EXTRAPOLATION_S",
    "DEFAULT_MAX_GAP_S",
    "camera_orientation",
    "camera_orientations",
    "interpolate_orientation",
]

#: How far (s) past the IMU's first/last sample a frame's orientation is clamped to it: five
#: periods of a 100 Hz IMU (the dissertation's 34.9 ms timeshift alone puts a frame's instant
#: that far from the IMU's first or last sample). Beyond it a frame has no orientation.
DEFAULT_MAX_EXTRAPOLATION_S = 0.05
#: Longest IMU gap (s) an orientation is interpolated across.
DEFAULT_MAX_GAP_S = 0.1


def _clean(stamp_ns, quat_xyzw):
    t = np.asarray(stamp_ns)
    q = np.asarray(quat_xyzw, dtype=np.float64)
    if t.ndim != 1 or t.size == 0 or q.shape != (t.size, 4):
        raise InputError(
            f"need stamps (N,) and quaternions (N, 4) with N >= 1, got {t.shape} and {q.shape}"
        )
    if t.dtype.kind not in "iu":
        raise InputError(f"stamps must be integer nanoseconds, got dtype {t.dtype}")
    if not np.all(np.isfinite(q)) or np.any(np.linalg.norm(q, axis=1) < 1e-9):
        raise InputError("quaternions must be finite and nonzero")
    t = t.astype(np.int64)
    order = np.argsort(t, kind="stable")
    t, q = t[order], q[order]
    # Slerp needs strictly increasing times: keep the first sample of repeated stamps.
    keep = np.concatenate([[True], np.diff(t) > 0])
    return t[keep], q[keep]


def interpolate_orientation(stamp_ns, quat_xyzw, query_ns) -> Rotation:
    """Orientation at ``query_ns`` by spherical linear interpolation (scipy ``Slerp``).

    Parameters
    ----------
    stamp_ns : ndarray, shape (N,), int64
        Sample stamps, nanoseconds (any order; repeated stamps keep the first sample).
    quat_xyzw : ndarray, shape (N, 4)
        Orientations at those stamps, (x, y, z, w), e.g. ``/imu`` R_WS.
    query_ns : int or ndarray, shape (Q,), int64
        Query stamps, nanoseconds. Queries outside ``[stamp_ns.min(), stamp_ns.max()]`` are
        clamped to the first/last sample (use :func:`camera_orientation`'s ``valid`` mask to
        know which were).

    Returns
    -------
    scipy.spatial.transform.Rotation
        One rotation per query (a single one for a scalar query).
    """
    t, q = _clean(stamp_ns, quat_xyzw)
    query = np.asarray(query_ns)
    if query.dtype.kind not in "iu":
        raise InputError(f"query stamps must be integer nanoseconds, got dtype {query.dtype}")
    scalar = query.ndim == 0
    qn = np.clip(np.atleast_1d(query).astype(np.int64), t[0], t[-1])
    rots = Rotation.from_quat(q)
    if t.size == 1:
        out = Rotation.from_quat(np.repeat(q, qn.size, axis=0))
    else:
        # Seconds relative to the first sample: int64 subtraction first keeps ns precision.
        ts = (t - t[0]) / NS_PER_S
        out = Slerp(ts, rots)((qn - t[0]) / NS_PER_S)
    return out[0] if scalar else out


def camera_orientation(
    imu_stamp_ns,
    imu_quat_xyzw,
    cam_stamp_ns,
    mount: MountCalibration,
    max_gap_s: float = 0.1,
) -> tuple[Rotation, np.ndarray]:
    """The camera's world orientation ``R_WC = R_WS(t_cam + timeshift) R_SC`` per camera stamp.

    Parameters
    ----------
    imu_stamp_ns : ndarray, shape (N,), int64
        IMU stamps (IMU clock), nanoseconds.
    imu_quat_xyzw : ndarray, shape (N, 4)
        IMU orientation ``R_WS`` (``/imu`` orientation, REP-103), (x, y, z, w).
    cam_stamp_ns : int or ndarray, shape (Q,), int64
        Camera stamps (camera clock), nanoseconds.
    mount : MountCalibration
        ``T_cam_imu`` (gives ``R_SC = R_CS^T``) and ``timeshift_cam_imu_s`` (Kalibr: the IMU
        stamps the camera's instant ``t_cam`` as ``t_cam + timeshift``).
    max_gap_s : float
        A query is valid when it lies inside the IMU's time range and its neighbouring IMU
        samples are at most this far apart, seconds.

    Returns
    -------
    R_world_cam : scipy.spatial.transform.Rotation
        ``R_WC``, one per camera stamp.
    valid : ndarray, shape (Q,) or (), bool
        Whether the IMU covered that instant.
    """
    t, q = _clean(imu_stamp_ns, imu_quat_xyzw)
    cam = np.asarray(cam_stamp_ns)
    if cam.dtype.kind not in "iu":
        raise InputError(f"camera stamps must be integer nanoseconds, got dtype {cam.dtype}")
    shift_ns = np.int64(round(mount.timeshift_cam_imu_s * NS_PER_S))
    query = cam.astype(np.int64) + shift_ns
    R_ws = interpolate_orientation(t, q, query)
    R_wc = R_ws * mount.R_imu_cam
    qa = np.atleast_1d(query)
    j = np.clip(np.searchsorted(t, qa, side="right"), 1, max(1, t.size - 1))
    gap = (t[j] - t[j - 1]) / NS_PER_S if t.size > 1 else np.zeros(qa.size)
    valid = (qa >= t[0]) & (qa <= t[-1]) & (gap <= max_gap_s)
    return R_wc, (valid[0] if cam.ndim == 0 else valid)


def camera_orientations(
    imu_stamp_ns: np.ndarray,
    imu_quat_xyzw: np.ndarray,
    cam_stamp_ns: np.ndarray,
    mount: MountCalibration,
    *,
    max_extrapolation_s: float = DEFAULT_MAX_EXTRAPOLATION_S,
    max_gap_s: float = DEFAULT_MAX_GAP_S,
) -> np.ndarray:
    """The camera's world orientation ``R_WC = R_WS(t_cam + timeshift) R_SC`` per frame.

    Only the IMU samples around the queries are interpolated (a window found by bisection),
    so a batch costs the same on a 10-minute series as on a 10-second one.

    Parameters
    ----------
    imu_stamp_ns : ndarray, shape (N,), int64
        IMU stamps (IMU clock), nanoseconds, increasing.
    imu_quat_xyzw : ndarray, shape (N, 4)
        ``R_WS`` (x, y, z, w); non-finite or zero rows are skipped.
    cam_stamp_ns : ndarray, shape (B,), int64
        Camera stamps of the frames, nanoseconds.
    mount : MountCalibration
    max_extrapolation_s : float
        Queries outside the IMU's range by at most this much take the nearest sample's
        orientation; farther ones have none (the ground pass's decision, docs/ground.md).
    max_gap_s : float
        Inside the range, queries across an IMU gap longer than this have none.

    Returns
    -------
    ndarray, shape (B, 3, 3)
        ``R_WC``; NaN matrices where there is no orientation.
    """
    stamps = np.asarray(cam_stamp_ns, dtype=np.int64).reshape(-1)
    out = np.full((stamps.size, 3, 3), np.nan)
    t = np.asarray(imu_stamp_ns, dtype=np.int64)
    if stamps.size == 0 or t.size == 0:
        return out
    q = stamps + np.int64(round(mount.timeshift_cam_imu_s * NS_PER_S))
    # The window: a few samples of margin around the queries' range.
    lo = max(int(np.searchsorted(t, q.min(), side="right")) - 3, 0)
    hi = min(int(np.searchsorted(t, q.max(), side="left")) + 3, t.size)
    ts, qs = t[lo:hi], np.asarray(imu_quat_xyzw, dtype=np.float64)[lo:hi]
    fin = np.isfinite(qs).all(axis=1) & (np.linalg.norm(qs, axis=1) > 1e-9)
    ts, qs = ts[fin], qs[fin]
    if ts.size == 0:
        return out
    R_WC, valid = camera_orientation(ts, qs, stamps, mount, max_gap_s=max_gap_s)
    valid = np.atleast_1d(valid)
    tol = round(max_extrapolation_s * NS_PER_S)
    # camera_orientation's range is the window's; the window reaches the series' ends
    # whenever a query lies beyond them, so these are the ends of the whole series.
    inside = (q >= ts[0]) & (q <= ts[-1])
    near_end = ~inside & (q >= ts[0] - tol) & (q <= ts[-1] + tol)
    # camera_orientation clamps outside the range: the nearest sample's orientation.
    valid = (valid & inside) | near_end
    out[valid] = R_WC.as_matrix().reshape(-1, 3, 3)[valid]
    return out
