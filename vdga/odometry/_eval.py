"""Trajectory errors against a reference (simulator truth): drift per metre, rotation error."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from vdga._errors import InputError

__all__ = ["relative_pose_error", "trajectory_errors"]


def _check(T_est, T_ref):
    a = np.asarray(T_est, dtype=np.float64)
    b = np.asarray(T_ref, dtype=np.float64)
    if a.ndim != 3 or a.shape[1:] != (4, 4) or a.shape != b.shape or len(a) < 2:
        raise InputError(
            f"need two (N, 4, 4) pose arrays of the same N >= 2, got {a.shape} and {b.shape}"
        )
    return a, b


def trajectory_errors(T_est, T_ref) -> dict:
    """Errors of a trajectory whose first pose is anchored at the reference's first position.

    The estimate's world frame is the IMU's (ENU, shared with the reference) but its origin
    is the first camera centre, so the estimate is shifted by the reference's first position
    (no rotation fit: the rotation error is part of what is measured).

    Parameters
    ----------
    T_est, T_ref : ndarray, shape (N, 4, 4)
        ``T_world_cam`` per frame, estimated and reference, metres.

    Returns
    -------
    dict
        ``path_m`` (reference path length), ``position_error_m`` (N,), ``final_error_m``,
        ``final_drift_pct`` (final position error / path length, %), ``horizontal_final_m``,
        ``vertical_final_m`` (signed, estimate - reference), ``vertical_rms_m``,
        ``rotation_error_deg`` (N,), ``rotation_median_deg``, ``rotation_p95_deg``,
        ``tilt_error_deg`` (N,) (angle between the estimated and true camera z in W... of the
        world up vector seen from the camera, i.e. the roll/pitch part) and its median.
    """
    a, b = _check(T_est, T_ref)
    p = a[:, :3, 3] - a[0, :3, 3] + b[0, :3, 3]
    q = b[:, :3, 3]
    err = p - q
    path = float(np.sum(np.linalg.norm(np.diff(q, axis=0), axis=1)))
    R_a = Rotation.from_matrix(a[:, :3, :3])
    R_b = Rotation.from_matrix(b[:, :3, :3])
    rot = np.degrees(np.linalg.norm((R_a.inv() * R_b).as_rotvec(), axis=1))
    # Tilt: the world up vector in C (what a ground plane measures), estimated vs true.
    up_a = R_a.inv().apply([0.0, 0.0, 1.0])
    up_b = R_b.inv().apply([0.0, 0.0, 1.0])
    tilt = np.degrees(np.arccos(np.clip(np.sum(up_a * up_b, axis=1), -1.0, 1.0)))
    pos = np.linalg.norm(err, axis=1)
    return {
        "path_m": path,
        "position_error_m": pos,
        "final_error_m": float(pos[-1]),
        "final_drift_pct": float(100.0 * pos[-1] / path) if path > 0 else float("nan"),
        "horizontal_final_m": float(np.linalg.norm(err[-1, :2])),
        "vertical_final_m": float(err[-1, 2]),
        "vertical_rms_m": float(np.sqrt(np.mean(err[:, 2] ** 2))),
        "rotation_error_deg": rot,
        "rotation_median_deg": float(np.median(rot)),
        "rotation_p95_deg": float(np.percentile(rot, 95)),
        "tilt_error_deg": tilt,
        "tilt_median_deg": float(np.median(tilt)),
    }


def relative_pose_error(T_est, T_ref, segment_m: float = 1.0) -> dict:
    """Relative pose error over segments of ``segment_m`` metres of reference path (KITTI-style).

    For every frame i the first frame j whose reference path length from i reaches
    ``segment_m`` gives the relative motions ``E_ref = T_ref,i^-1 T_ref,j`` and ``E_est``;
    the error is ``E_est^-1 E_ref``.

    Parameters
    ----------
    T_est, T_ref : ndarray, shape (N, 4, 4)
        ``T_world_cam`` per frame, estimated and reference, metres.
    segment_m : float
        Segment length along the reference path, metres.

    Returns
    -------
    dict
        ``segments`` (count), ``translation_pct`` (median translation error / segment length,
        %), ``translation_p95_pct``, ``rotation_deg_per_m`` (median rotation error /
        segment length), ``scale_ratio`` (median of estimated / reference segment
        displacement: 0 = the estimate does not move, 1 = right scale). NaN when the path is
        shorter than one segment.
    """
    a, b = _check(T_est, T_ref)
    if not (np.isfinite(segment_m) and segment_m > 0):
        raise InputError(f"segment_m must be positive, got {segment_m!r}")
    steps = np.linalg.norm(np.diff(b[:, :3, 3], axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(steps)])
    j = np.searchsorted(cum, cum + segment_m, side="left")
    i = np.nonzero(j < len(cum))[0]
    j = j[i]
    nan = float("nan")
    if i.size == 0:
        return {"segments": 0, "translation_pct": nan, "translation_p95_pct": nan,
                "rotation_deg_per_m": nan, "scale_ratio": nan}  # fmt: skip
    E_a = np.linalg.inv(a[i]) @ a[j]
    E_b = np.linalg.inv(b[i]) @ b[j]
    E = np.linalg.inv(E_a) @ E_b
    length = cum[j] - cum[i]
    t_err = np.linalg.norm(E[:, :3, 3], axis=1) / length
    r_err = np.degrees(np.linalg.norm(Rotation.from_matrix(E[:, :3, :3]).as_rotvec(), axis=1))
    d_a = np.linalg.norm(a[j, :3, 3] - a[i, :3, 3], axis=1)
    d_b = np.linalg.norm(b[j, :3, 3] - b[i, :3, 3], axis=1)
    return {
        "segments": int(i.size),
        "translation_pct": float(100 * np.median(t_err)),
        "translation_p95_pct": float(100 * np.percentile(t_err, 95)),
        "rotation_deg_per_m": float(np.median(r_err / length)),
        "scale_ratio": float(np.median(d_a / np.maximum(d_b, 1e-9))),
    }
