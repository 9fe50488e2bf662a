"""The ground pass: depth frames -> ground plane per frame, in the world frame via the IMU.

One implementation of "stream a recording's depth frames, estimate the ground plane of each
(:class:`vdga.ground.NormalRansacGround`, gravity prior from the IMU), rotate it into the world
with the IMU orientation interpolated at ``t_cam + timeshift`` and the mount", used by
``vdga ground`` (:func:`ground_table`), ``vdga gait`` (ground features), ``vdga process``
(batches of its streaming pass) and ``vdga live`` / ``vdga view`` (one frame at a time).

Orientation at the recording's ends (the decision, also in docs/ground.md): a frame whose
IMU-clock instant ``t_cam + timeshift`` lies outside the IMU's samples by at most
``max_extrapolation_s`` (default 0.05 s, five periods of a 100 Hz IMU; the dissertation's
34.9 ms timeshift alone puts a frame's instant that far from the IMU's first or last sample)
takes the nearest sample's orientation (clamped). Beyond it the frame has no orientation: no
gravity prior, NaN world normal and inclinations, while its status and camera-frame plane stay
what the depth gives. Inside the IMU's range, IMU gaps longer than ``max_gap_s`` (0.1 s) are
not bridged (:func:`vdga.geometry.camera_orientation`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from vdga._errors import InputError, RecordingError
from vdga._log import logger
from vdga.conventions import NS_PER_S, FrameStatus
from vdga.geometry import MountCalibration, PinholeCamera
from vdga.pipeline._frames import STATUS_CODES, FrameColumns

__all__ = [
    "DEFAULT_MAX_EXTRAPOLATION_S",
    "DEFAULT_MAX_GAP_S",
    "GroundPass",
    "GroundRow",
    "camera_orientations",
    "ground_table",
    "imu_orientation_series",
]

#: How far (s) past the IMU's first/last sample a frame's orientation is clamped to it.
DEFAULT_MAX_EXTRAPOLATION_S = 0.05
#: Longest IMU gap (s) an orientation is interpolated across.
DEFAULT_MAX_GAP_S = 0.1
_NAN3 = np.full(3, np.nan)
_NAN33 = np.full((3, 3), np.nan)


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
        orientation; farther ones have none (see the module docstring).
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
    from vdga.geometry import camera_orientation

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

    :class:`vdga.geometry.TiltBiasCorrector` (centred, fitted on the whole series; needs >= 4
    s), then :func:`vdga.geometry.smooth_if_consistent` (kept only when the gyro agrees). The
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
        from vdga.geometry import TiltBiasCorrector, smooth_if_consistent

        tilt = TiltBiasCorrector(accel_bias_m_s2=accel_bias_m_s2).fit(t, q, accel_m_s2)
        q = tilt.correct(t, q)
        # The same offline chain as `vdga process` (pipeline.orientation_smoothing).
        q_s, _ = smooth_if_consistent(t, q, gyro_rad_s)
        if q_s is not None:
            good = np.all(np.isfinite(q_s), axis=1)
            t, q = t[good], q_s[good]
    return t, q


@dataclass
class GroundRow:
    """One depth frame's ground result (a row of ground.csv before formatting).

    Attributes
    ----------
    stamp_ns : int
        Camera stamp of the frame, nanoseconds.
    status : str
        ``ok`` | ``no_plane`` | ``invalid_frame`` (:class:`vdga.conventions.FrameStatus`).
    normal_c : ndarray, shape (3,)
        Unit normal in C toward the camera; NaN unless ``ok``.
    normal_w : ndarray, shape (3,)
        ``R_WC normal_c``; NaN unless ``ok`` and the frame has an orientation.
    height_m : float
        Camera's distance to the plane, metres; NaN unless ``ok``.
    inliers : int
    inlier_ratio, quality : float
    ms : float
        Time of the estimate and the rotation, milliseconds.
    has_orientation : bool
        Whether ``R_WC`` was known (gravity prior used, world normal defined).
    plane : vdga.ground.PlaneEstimate or None
        The estimator's result (None when it raised on the frame).
    """

    stamp_ns: int
    status: str
    normal_c: np.ndarray
    normal_w: np.ndarray
    height_m: float
    inliers: int
    inlier_ratio: float
    quality: float
    ms: float
    has_orientation: bool
    plane: Any = None


class _PassColumns(FrameColumns):
    """FrameColumns plus each frame's R_WC (tools/eval_ground.py rotates the truth with it)."""

    _SPEC: ClassVar[dict] = {**FrameColumns._SPEC, "R_world_cam": (np.float64, (3, 3))}


class GroundPass:
    """Ground plane of a stream of depth frames, with the world frame from the IMU.

    Parameters
    ----------
    camera : PinholeCamera
        Intrinsics of the depth frames.
    mount : MountCalibration, optional
        ``T_cam_imu`` and time offset; without it there is no orientation (no gravity prior,
        NaN world normals).
    config : vdga.ground.GroundConfig, optional
        Estimator settings.
    random_state : int
        Seed of the estimator (its generator is carried across the frames).
    max_extrapolation_s, max_gap_s : float
        Orientation at the IMU's ends and across its gaps (:func:`camera_orientations`).
    batch : int
        Frames whose orientation is interpolated in one call (:meth:`run`).

    Attributes
    ----------
    columns_ : FrameColumns
        After :meth:`run`: one row per frame (``stamp_ns``, ``status`` (code, index into
        ``FrameStatus.ALL``), ``normal_w``, ``normal_c``, ``height_m``, ``inliers``,
        ``inlier_ratio``, ``quality``, ``ms``, ``R_world_cam`` (3, 3), NaN without orientation).
    n_without_orientation_ : int
        Frames (of :meth:`frame` calls) that had no orientation.
    n_exceptions_ : int
        Frames on which the estimator raised (counted ``invalid_frame``).
    estimator_ : NormalRansacGround
        The per-frame estimator (its ``points_c_``/``inlier_mask_`` describe the last frame).
    """

    def __init__(
        self,
        *,
        camera: PinholeCamera,
        mount: MountCalibration | None = None,
        config=None,
        random_state: int = 0,
        max_extrapolation_s: float = DEFAULT_MAX_EXTRAPOLATION_S,
        max_gap_s: float = DEFAULT_MAX_GAP_S,
        batch: int = 64,
    ) -> None:
        self.camera = camera
        self.mount = mount
        self.config = config
        self.random_state = random_state
        self.max_extrapolation_s = max_extrapolation_s
        self.max_gap_s = max_gap_s
        self.batch = batch

    def _estimator(self):
        est = self.__dict__.get("estimator_")
        if est is None:
            from vdga.ground import NormalRansacGround

            est = self.estimator_ = NormalRansacGround(
                config=self.config, random_state=self.random_state
            )
            self.n_without_orientation_ = 0
            self.n_exceptions_ = 0
        return est

    def orientations(
        self, imu_stamp_ns: np.ndarray | None, imu_quat_xyzw: np.ndarray | None, cam_stamp_ns
    ) -> np.ndarray:
        """``R_WC`` (B, 3, 3) of frames from IMU samples (NaN where none; see the module)."""
        stamps = np.asarray(cam_stamp_ns, dtype=np.int64).reshape(-1)
        if self.mount is None or imu_stamp_ns is None or len(imu_stamp_ns) == 0:
            return np.full((stamps.size, 3, 3), np.nan)
        return camera_orientations(
            imu_stamp_ns, imu_quat_xyzw, stamps, self.mount,
            max_extrapolation_s=self.max_extrapolation_s, max_gap_s=self.max_gap_s,
        )  # fmt: skip

    def frame(
        self, frame, R_WC: np.ndarray | None, *, camera: PinholeCamera | None = None
    ) -> GroundRow:
        """The ground of one depth frame (the per-frame part, also used by the live loop).

        Parameters
        ----------
        frame : vdga.records.DepthFrame
        R_WC : ndarray, shape (3, 3), or None
            Camera orientation in W (NaN or None: unknown). Gives the gravity prior (down in
            C = -(third row of R_WC)) and the world normal.
        camera : PinholeCamera, optional
            Overrides the pass's camera (a live camera-info update).

        Returns
        -------
        GroundRow
        """
        est = self._estimator()
        perf = time.perf_counter
        a = perf()
        has_R = R_WC is not None and bool(np.isfinite(R_WC[0, 0]))
        try:
            est.estimate(
                frame.depth_m,
                self.camera if camera is None else camera,
                gravity_c=-R_WC[2] if has_R else None,
            )
            plane = est.plane_
            status = plane.status
        except InputError as exc:
            # The estimator's contract is a status, not an exception; keep going.
            self.n_exceptions_ += 1
            logger.warning("frame %d: %s", frame.stamp_ns, exc)
            plane, status = None, FrameStatus.INVALID_FRAME
        if status == FrameStatus.OK:
            n_c = np.asarray(plane.normal_c, dtype=np.float64)
            h = float(plane.height_m)
            n_w = R_WC @ n_c if has_R else _NAN3
        else:
            n_c = n_w = _NAN3
            h = math.nan
        if not has_R:
            self.n_without_orientation_ += 1
        return GroundRow(
            stamp_ns=int(frame.stamp_ns),
            status=status,
            normal_c=n_c,
            normal_w=n_w,
            height_m=h,
            inliers=int(plane.inliers) if plane is not None else 0,
            inlier_ratio=float(plane.inlier_ratio) if plane is not None else math.nan,
            quality=float(getattr(plane, "quality", math.nan)) if plane is not None else math.nan,
            ms=(perf() - a) * 1e3,
            has_orientation=has_R,
            plane=plane,
        )

    def run(
        self,
        frames: Iterable,
        imu_stamp_ns: np.ndarray | None = None,
        imu_quat_xyzw: np.ndarray | None = None,
        *,
        progress: Callable[[int], None] | None = None,
    ) -> GroundPass:
        """Estimate every frame of an iterable of depth frames (other records are skipped).

        Parameters
        ----------
        frames : iterable of vdga.records.Record
            E.g. ``rec.stream({StreamKind.DEPTH})``; consumed once, ``batch`` frames at a time
            (memory does not grow with the recording; images are not kept).
        imu_stamp_ns : ndarray, shape (N,), int64, optional
            The whole IMU series' stamps (None: no orientation).
        imu_quat_xyzw : ndarray, shape (N, 4), optional
            Its ``R_WS``.
        progress : callable(done), optional
            Called after every batch with the number of frames done.

        Returns
        -------
        self
        """
        from vdga.records import DepthFrame

        self.columns_ = cols = _PassColumns()
        # A fresh estimator (seed, previous-plane seeding, counters): a second run() gives
        # what a new GroundPass would.
        self.__dict__.pop("estimator_", None)
        self._estimator()
        it = iter(frames)
        while True:
            batch = []
            for r in it:
                if isinstance(r, DepthFrame):
                    batch.append(r)
                    if len(batch) == self.batch:
                        break
            if not batch:
                break
            stamps = np.fromiter((r.stamp_ns for r in batch), np.int64, len(batch))
            R_all = self.orientations(imu_stamp_ns, imu_quat_xyzw, stamps)
            for k, r in enumerate(batch):
                row = self.frame(r, R_all[k])
                cols.append(
                    stamp_ns=row.stamp_ns, status=STATUS_CODES[row.status],
                    normal_w=row.normal_w, normal_c=row.normal_c, height_m=row.height_m,
                    inliers=row.inliers, inlier_ratio=row.inlier_ratio, quality=row.quality,
                    ms=row.ms, R_world_cam=R_all[k] if row.has_orientation else _NAN33,
                )  # fmt: skip
            if progress is not None:
                progress(cols.n)
        return self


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
