"""Orientation interpolation and the camera's world orientation through the IMU and mount."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from vdga._errors import InputError
from vdga.conventions import NS_PER_S
from vdga.geometry._mount import MountCalibration

__all__ = ["camera_orientation", "interpolate_orientation"]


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
