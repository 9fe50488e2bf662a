"""The ground pass: depth frames -> ground plane per frame, in the world frame via the IMU.

One implementation of "estimate the ground plane of each depth frame
(:class:`NormalRansacGround`, gravity prior from the IMU), rotate it into the world with the
IMU orientation interpolated at ``t_cam + timeshift`` and the mount"
(:func:`vdga.geometry.camera_orientations`), used by ``vdga ground``
(:func:`vdga.pipeline.ground_table`), ``vdga gait`` (ground features), ``vdga process``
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

from vdga._errors import InputError
from vdga._log import logger
from vdga.conventions import FrameStatus
from vdga.geometry import MountCalibration, PinholeCamera
from vdga.geometry._interp import (
    DEFAULT_MAX_EXTRAPOLATION_S,
    DEFAULT_MAX_GAP_S,
    camera_orientations,
)

__all__ = ["STATUS_CODES", "FrameColumns", "GroundPass", "GroundRow"]

_NAN3 = np.full(3, np.nan)
_NAN33 = np.full((3, 3), np.nan)


#: Integer code of each status in the columns (index into FrameStatus.ALL).
STATUS_CODES = {s: i for i, s in enumerate(FrameStatus.ALL)}


class FrameColumns:
    """Columns of per-frame results, grown by doubling (amortised O(1) appends).

    Attributes (after :meth:`arrays`)
    ---------------------------------
    stamp_ns : (N,) int64, camera time of each frame.
    status : (N,) int8, index into ``FrameStatus.ALL``.
    normal_w : (N, 3) float64, world normal (NaN without a plane or without orientation).
    normal_c : (N, 3) float64, camera-frame normal (NaN without a plane).
    height_m : (N,) float64.
    inliers : (N,) int64; inlier_ratio : (N,) float64; quality : (N,) float64.
    ms : (N,) float64, compute time of the frame's work, milliseconds.
    """

    _SPEC: ClassVar[dict] = {
        "stamp_ns": (np.int64, ()),
        "status": (np.int8, ()),
        "normal_w": (np.float64, (3,)),
        "normal_c": (np.float64, (3,)),
        "height_m": (np.float64, ()),
        "inliers": (np.int64, ()),
        "inlier_ratio": (np.float64, ()),
        "quality": (np.float64, ()),
        "ms": (np.float64, ()),
    }

    def __init__(self, capacity: int = 1024) -> None:
        self.n = 0
        self._capacity = capacity
        self._cols = {
            k: np.empty((capacity, *shape), dtype) for k, (dtype, shape) in self._SPEC.items()
        }

    def _grow(self) -> None:
        for k, a in self._cols.items():
            b = np.empty((2 * a.shape[0], *a.shape[1:]), a.dtype)
            b[: self.n] = a[: self.n]
            self._cols[k] = b
        self._capacity *= 2

    def append(self, **values: object) -> int:
        """Add one frame's values (every column); returns its index."""
        if self.n == self._capacity:
            self._grow()
        i = self.n
        for k, v in values.items():
            self._cols[k][i] = v
        self.n += 1
        return i

    def arrays(self) -> dict[str, np.ndarray]:
        """Views of the filled part of each column."""
        return {k: a[: self.n] for k, a in self._cols.items()}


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
            from vdga.ground._estimator import NormalRansacGround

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
