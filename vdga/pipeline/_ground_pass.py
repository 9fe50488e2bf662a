"""The ground pass over a whole recording: ``vdga ground`` and tools/eval_ground.py.

:func:`ground_table` streams a recording's depth frames through :class:`vdga.ground.GroundPass`
with the IMU orientation corrected first (:func:`imu_orientation_series`); ``vdga process``
runs the same pass in its streaming pass (:mod:`vdga.pipeline._pass`) and corrects its world
normals after it.
"""

from __future__ import annotations

import numpy as np

from vdga._errors import RecordingError
from vdga.conventions import NS_PER_S, FrameStatus
from vdga.ground import GroundPass

__all__ = ["ground_table", "imu_orientation_series"]


def imu_orientation_series(
    stamp_ns: np.ndarray,
    quat_xyzw: np.ndarray,
    accel_m_s2: np.ndarray,
    gyro_rad_s: np.ndarray,
    *,
    tilt_correction: bool = True,
    accel_bias_m_s2=None,
) -> tuple[np.ndarray, np.ndarray]:
    """The IMU orientation ``vdga ground`` uses: tilt-corrected and gyro-smoothed (offline).

    :class:`vdga.geometry.OrientationCorrection`: the tilt bias (centred, fitted on the whole
    series; needs >= 4 s), then the gyro smoothing (kept only when the gyro agrees). The
    corrected orientation gives both the gravity prior and the world normal. ``vdga process``
    corrects its world normals after its streaming pass instead (same rotation; its gravity
    prior keeps the raw orientation).

    Parameters
    ----------
    stamp_ns : ndarray, shape (N,), int64
        Finite IMU samples' stamps.
    quat_xyzw : ndarray, shape (N, 4)
        ``R_WS``.
    accel_m_s2, gyro_rad_s : ndarray, shape (N, 3)
        Specific force and angular velocity in S.
    tilt_correction : bool
        False returns the series unchanged.
    accel_bias_m_s2 : array-like, shape (3,), optional
        The accelerometer's known bias in S, m/s^2, held fixed by the tilt fit
        (``TiltBiasCorrector(accel_bias_m_s2=...)``); None estimates it from the walk.

    Returns
    -------
    stamp_ns : ndarray, shape (M,), int64
    quat_xyzw : ndarray, shape (M, 4)
    """
    t, q = stamp_ns, quat_xyzw
    if tilt_correction and t.size >= 2 and t[-1] - t[0] >= 4 * NS_PER_S:
        from vdga.geometry import OrientationCorrection

        # The same offline chain as `vdga process` (pipeline.orientation_smoothing).
        oc = OrientationCorrection(accel_bias_m_s2=accel_bias_m_s2).fit(
            t, q, accel_m_s2, gyro_rad_s
        )
        if oc.smoothing_error_ is not None:
            raise oc.smoothing_error_
        t, q = oc.series()
    return t, q


def ground_table(
    rec,
    mount=None,
    config=None,
    *,
    random_state: int = 0,
    progress=None,
    tilt_correction: bool = True,
    accel_bias_m_s2=None,
) -> dict:
    """Run the ground pass over a recording's depth frames (``vdga ground``, tools/eval_ground).

    Parameters
    ----------
    rec : vdga.io.Recording
        An open recording with a depth stream.
    mount : vdga.geometry.MountCalibration, optional
        ``T_cam_imu`` and time offset; with the recording's IMU orientation it gives the world
        frame (``R_WC = R_WS(t_cam + timeshift) R_SC``) and the gravity prior. Without it (or
        without an IMU) the world columns are NaN and no prior is used.
    config : vdga.ground.GroundConfig, optional
        Estimator settings.
    random_state : int
        Seed of the estimator.
    progress : callable(done, total), optional
        Called every batch.
    tilt_correction : bool
        Tilt-correct and smooth the orientation first (:func:`imu_orientation_series`).
    accel_bias_m_s2 : array-like, shape (3,), optional
        The accelerometer's known bias for the tilt correction (m/s^2, frame S).

    Returns
    -------
    dict of ndarray
        ``stamp_ns`` (F,) int64, ``status`` (F,) str, ``normal_c`` (F, 3), ``normal_w`` (F, 3),
        ``height_m`` (F,), ``incl_x_deg``, ``incl_y_deg`` (F,), ``inliers`` (F,) int,
        ``inlier_ratio``, ``quality``, ``ms`` (F,), ``R_world_cam`` (F, 3, 3) (NaN where the
        frame has no orientation: see the module docstring for the recording's ends),
        ``t0_ns`` (int: first stamp of depth or IMU), ``n_ok``.
    """
    from vdga.ground import inclinations_deg
    from vdga.records import StreamKind

    camera = rec.intrinsics(mount)
    if camera is None:
        raise RecordingError(
            rec.path, "no camera info in the recording and no intrinsics in the mount file"
        )
    imu_t = imu_q = None
    if mount is not None and rec.has(StreamKind.IMU):
        imu = rec.read_imu()
        fin = imu.finite
        if fin.sum() >= 2:
            imu_t, imu_q = imu_orientation_series(
                imu.stamp_ns[fin], imu.quat_xyzw[fin], imu.accel_m_s2[fin], imu.gyro_rad_s[fin],
                tilt_correction=tilt_correction, accel_bias_m_s2=accel_bias_m_s2,
            )  # fmt: skip
    total = rec.topics.get(rec.topic_map.depth, ("", 0))[1]
    gp = GroundPass(camera=camera, mount=mount, config=config, random_state=random_state)
    gp.run(
        rec.stream({StreamKind.DEPTH}), imu_t, imu_q,
        progress=None if progress is None else (lambda done: progress(done, total)),
    )  # fmt: skip
    out = {k: np.array(v) for k, v in gp.columns_.arrays().items()}
    out["status"] = np.array(FrameStatus.ALL)[out["status"].astype(int)].astype(str)
    out["incl_x_deg"], out["incl_y_deg"] = inclinations_deg(out["normal_w"])
    firsts = [int(out["stamp_ns"].min())] if out["stamp_ns"].size else []
    if imu_t is not None and imu_t.size:
        firsts.append(int(imu_t.min()))
    out["t0_ns"] = min(firsts) if firsts else 0
    out["n_ok"] = int(np.sum(out["status"] == FrameStatus.OK))
    return out
