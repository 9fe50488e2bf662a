"""Logging of vdga's streams and results to a Rerun ``RecordingStream``."""

from __future__ import annotations

import time

import numpy as np
import rerun as rr
from scipy.spatial.transform import Rotation

from vdga._errors import InputError
from vdga.geometry import PinholeCamera
from vdga.viz._layout import TIMELINE, Paths, blueprint

__all__ = ["RerunVisualizer"]

_INLIER_RGB = np.array([40, 200, 80], dtype=np.uint8)
_OUTLIER_RGB = np.array([160, 160, 160], dtype=np.uint8)
_PLANE_RGBA = (60, 140, 255, 110)
_TRAJECTORY_RGB = {"odometry": (255, 150, 0), "truth": (120, 120, 255)}


def _stamps(stamp_ns: object, name: str = "stamp_ns") -> np.ndarray:
    """Nanosecond stamps as a 1-D int64 array (a scalar becomes one sample)."""
    t = np.atleast_1d(np.asarray(stamp_ns))
    if t.ndim != 1 or not (np.issubdtype(t.dtype, np.integer)):
        raise InputError(f"{name} must be int64 nanoseconds of shape (N,), got {t.dtype} {t.shape}")
    return t.astype(np.int64, copy=False)


def _column(values: object, n: int, name: str, width: int | None = None) -> np.ndarray:
    """Values of N samples as float64 (N,) or (N, width), checked against the stamps."""
    v = np.asarray(values, dtype=np.float64)
    if width is None:
        v = np.atleast_1d(v)
        ok = v.shape == (n,)
    else:
        v = v.reshape(-1, width) if v.ndim == 1 and v.size == width and n == 1 else v
        ok = v.shape == (n, width)
    if not ok:
        want = f"({n},)" if width is None else f"({n}, {width})"
        raise InputError(f"{name} must have shape {want} to match the stamps, got {v.shape}")
    return v


def _time(stamp_ns: int) -> np.datetime64:
    return np.datetime64(int(stamp_ns), "ns")


class _SeriesBuffer:
    """Samples of one scalar entity collected until they are sent as one column batch.

    Per-sample ``rr.log`` costs tens of microseconds each; one ``send_columns`` of a few
    hundred samples costs about as much as one log. Callers that hand over one sample per
    depth frame (the ground series) therefore go through this buffer too.
    """

    __slots__ = ("n", "path", "stamps", "values")

    def __init__(self, path: str) -> None:
        self.path = path
        self.stamps: list[np.ndarray] = []
        self.values: list[np.ndarray] = []
        self.n = 0

    def add(self, stamps: np.ndarray, values: np.ndarray) -> None:
        self.stamps.append(stamps)
        self.values.append(values)
        self.n += len(stamps)

    def send(self, rec: rr.RecordingStream) -> None:
        if self.n == 0:
            return
        t = np.concatenate(self.stamps)
        v = np.concatenate(self.values)
        self.stamps.clear()
        self.values.clear()
        self.n = 0
        rec.send_columns(
            self.path,
            indexes=[rr.TimeColumn(TIMELINE, timestamp=t.astype("datetime64[ns]"))],
            columns=rr.Scalars.columns(scalars=v),
        )


class RerunVisualizer:
    """Log vdga's streams and results to a Rerun recording, on the sensor-time timeline.

    Entity paths and the layout are those of :mod:`vdga.viz._layout` (:class:`vdga.viz.Paths`).
    Images, poses, clouds and planes are logged per frame; time series (IMU, FSR, phase,
    ground series) are collected and sent in column batches (``send_columns``), at least every
    ``flush_interval_s`` of wall time or ``flush_samples`` samples, and on :meth:`flush` /
    :meth:`close`.

    Parameters
    ----------
    recording : rerun.RecordingStream
        Where to log. The library never logs to Rerun's global stream; sinks (file, viewer)
        are the caller's choice (see :func:`vdga.viz.open_recording_stream`).
    image_every : int, default 1
        Log every n-th depth/intensity image (clouds, poses and series are not thinned).
        Images dominate a ``.rrd``'s size (224 x 171 float32 = 150 kB a frame).
    max_visual_rate_hz : float, optional
        Log the 3-D views (depth, intensity, cloud, plane patch, camera pose) at most this
        often in sensor time (e.g. 15 Hz: every 3rd frame of a 45 fps camera); every time
        series stays complete. Rate-based, so a caller's own thinning does not compound with
        it. None: no limit. Each logged view costs 0.1-0.7 ms of CPU here (a 224 x 171 depth
        image the most), against about 1.5 ms of processing a frame.
    flush_samples : int, default 2000
        Send a series' buffer once it holds this many samples.
    flush_interval_s : float, default 0.5
        ... or once this much wall time passed since the last send (live viewing).
    plane_size_m : float, default 1.0
        Side of the square ground patch drawn for a fitted plane.
    send_blueprint : bool, default True
        Send vdga's layout (:func:`vdga.viz.blueprint`) on the stream at once.
    """

    def __init__(
        self,
        recording: rr.RecordingStream,
        *,
        image_every: int = 1,
        max_visual_rate_hz: float | None = None,
        flush_samples: int = 2000,
        flush_interval_s: float = 0.5,
        plane_size_m: float = 1.0,
        send_blueprint: bool = True,
    ) -> None:
        if not isinstance(recording, rr.RecordingStream):
            raise InputError(
                f"RerunVisualizer needs a rerun.RecordingStream, got {type(recording).__name__}"
            )
        if image_every < 1:
            raise InputError(f"image_every must be >= 1, got {image_every}")
        self.recording = recording
        if max_visual_rate_hz is not None and not max_visual_rate_hz > 0:
            raise InputError(f"max_visual_rate_hz must be > 0, got {max_visual_rate_hz}")
        self.image_every = int(image_every)
        self.max_visual_rate_hz = max_visual_rate_hz
        self._min_gap_ns = (
            0 if max_visual_rate_hz is None else int(1e9 / max_visual_rate_hz) - 1_000_000
        )  # 1 ms slack: 45 fps stamps with jitter still give every 3rd frame at 15 Hz
        self._last_visual: dict[str, int] = {}
        self.flush_samples = int(flush_samples)
        self.flush_interval_s = float(flush_interval_s)
        self.plane_size_m = float(plane_size_m)
        self._buffers: dict[str, _SeriesBuffer] = {}
        self._last_send = time.monotonic()
        self._n_depth = 0
        self._n_intensity = 0
        self._closed = False
        if send_blueprint:
            # With the data, so that any stream (a file written by `vdga process`, a spawned
            # viewer) opens on vdga's layout.
            recording.send_blueprint(blueprint(), make_active=True, make_default=True)
        self._log_static_styles()

    # -- static setup ------------------------------------------------------------------------

    def _log_static_styles(self) -> None:
        rec = self.recording
        # Only our own timeline: log_time/log_tick would add two index columns per row.
        rec.set_log_time_enabled(False)
        rec.set_log_tick_enabled(False)
        rec.log(Paths.WORLD, rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        rec.log(Paths.CLOUD, rr.Points3D.from_fields(radii=0.008), static=True)
        axes = ["x", "y", "z"]
        rgb = [(230, 60, 60), (60, 180, 60), (60, 90, 230)]
        for path, names in (
            (Paths.GYRO, [f"ω_{a}" for a in axes]),
            (Paths.ACCEL, [f"a_{a}" for a in axes]),
            (Paths.ORIENTATION, ["roll", "pitch", "yaw"]),
        ):
            rec.log(path, rr.SeriesLines(names=names, colors=rgb), static=True)
        for path, name, color in (
            (Paths.FSR, "FSR voltage", (200, 120, 30)),
            (Paths.PHASE_REF, "reference (heel strikes)", (90, 90, 90)),
            (Paths.PHASE_EST, "estimate", (220, 40, 120)),
            (Paths.PHASE_TRUE, "truth (simulator)", (40, 160, 220)),
            (Paths.INCL_X, "about x", (230, 60, 60)),
            (Paths.INCL_Y, "about y", (60, 180, 60)),
            (Paths.HEIGHT, "camera height", (60, 90, 230)),
        ):
            rec.log(path, rr.SeriesLines(names=name, colors=color), static=True)
        rec.log(
            Paths.HEEL_STRIKE,
            rr.SeriesPoints(names="heel strike", colors=(220, 30, 30), markers="down",
                            marker_sizes=6.0),
            static=True,
        )  # fmt: skip

    def _due(self, kind: str, stamp_ns: int) -> bool:
        """Whether a heavy visual of this kind is logged at this stamp (rate limit)."""
        if self._min_gap_ns <= 0:
            return True
        last = self._last_visual.get(kind)
        if last is not None and 0 <= stamp_ns - last < self._min_gap_ns:
            return False
        self._last_visual[kind] = int(stamp_ns)
        return True

    def _set_time(self, stamp_ns: int) -> None:
        self.recording.set_time(TIMELINE, timestamp=_time(stamp_ns))

    # -- per-frame data ----------------------------------------------------------------------

    def log_camera(self, camera: PinholeCamera) -> None:
        """Log the camera's intrinsics (static pinhole at ``world/camera/image``, frame C)."""
        self.recording.log(
            Paths.IMAGE,
            rr.Pinhole(
                image_from_camera=camera.K,
                resolution=[camera.width, camera.height],
                camera_xyz=rr.ViewCoordinates.RDF,
                image_plane_distance=0.15,
            ),
            static=True,
        )

    def log_depth(self, stamp_ns: int, depth_m: np.ndarray) -> None:
        """Log a depth image.

        Parameters
        ----------
        stamp_ns : int
            Camera time, ns.
        depth_m : ndarray, shape (H, W), float32
            z-depth in metres, NaN = invalid (shown as no data: Rerun's invalid depth is 0).
        """
        self._n_depth += 1
        if (self._n_depth - 1) % self.image_every or not self._due("depth", stamp_ns):
            return
        d = np.asarray(depth_m, dtype=np.float32)
        if d.ndim != 2:
            raise InputError(f"depth_m must be an (H, W) image, got shape {d.shape}")
        self._set_time(stamp_ns)
        self.recording.log(Paths.DEPTH, rr.DepthImage(np.nan_to_num(d, nan=0.0), meter=1.0))

    def log_intensity(self, stamp_ns: int, img: np.ndarray) -> None:
        """Log an amplitude image, shape (H, W), uint8 or uint16."""
        self._n_intensity += 1
        if (self._n_intensity - 1) % self.image_every or not self._due("intensity", stamp_ns):
            return
        img = np.asarray(img)
        if img.ndim != 2:
            raise InputError(f"intensity image must be (H, W), got shape {img.shape}")
        self._set_time(stamp_ns)
        self.recording.log(Paths.INTENSITY, rr.Image(img, color_model="L"))

    def log_camera_pose(self, stamp_ns: int, T_world_cam: np.ndarray) -> None:
        """Log the camera pose: T_world_cam (4, 4) maps frame C into W, metres."""
        T = np.asarray(T_world_cam, dtype=np.float64)
        if T.shape != (4, 4):
            raise InputError(f"T_world_cam must be 4x4, got shape {T.shape}")
        if not self._due("pose", stamp_ns):
            return
        self._set_time(stamp_ns)
        self.recording.log(Paths.CAMERA, rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))

    def log_cloud(
        self, stamp_ns: int, points_c: np.ndarray, inlier_mask: np.ndarray | None = None
    ) -> None:
        """Log the downsampled cloud, inliers of the ground plane green, the rest grey.

        Parameters
        ----------
        points_c : ndarray, shape (N, 3)
            Points in frame C, metres (drawn under the camera pose, hence in the world).
        inlier_mask : ndarray of bool, shape (N,), optional
            Plane inliers; all grey when None.
        """
        if not self._due("cloud", stamp_ns):
            return
        p = np.asarray(points_c, dtype=np.float32).reshape(-1, 3)
        colors = np.broadcast_to(_OUTLIER_RGB, p.shape).copy()
        if inlier_mask is not None:
            m = np.asarray(inlier_mask, dtype=bool)
            if m.shape != (len(p),):
                raise InputError(f"inlier_mask must have shape ({len(p)},), got {m.shape}")
            colors[m] = _INLIER_RGB
        self._set_time(stamp_ns)
        self.recording.log(Paths.CLOUD, rr.Points3D(p, colors=colors))

    def log_plane(
        self,
        stamp_ns: int,
        normal_w: np.ndarray,
        height_m: float,
        T_world_cam: np.ndarray,
    ) -> None:
        """Log the fitted ground plane as a square patch in the world.

        The patch is centred where the optical axis meets the plane (or below the camera when
        it looks away from the ground), so it covers the part of the ground the camera sees.

        Parameters
        ----------
        normal_w : ndarray, shape (3,)
            Unit normal in W, pointing from the ground toward the camera. Non-finite (no plane
            this frame) clears the patch.
        height_m : float
            Camera's perpendicular distance to the plane, metres.
        T_world_cam : ndarray, shape (4, 4)
            Camera pose at ``stamp_ns``.
        """
        if not self._due("plane", stamp_ns):
            return
        n = np.asarray(normal_w, dtype=np.float64).reshape(3)
        T = np.asarray(T_world_cam, dtype=np.float64)
        self._set_time(stamp_ns)
        if not (np.all(np.isfinite(n)) and np.isfinite(height_m) and np.all(np.isfinite(T))):
            self.recording.log(Paths.PLANE, rr.Clear(recursive=False))
            return
        n = n / np.linalg.norm(n)
        cam = T[:3, 3]
        axis = T[:3, 2]
        foot = cam - height_m * n
        along = -float(n @ axis)  # > 0 when the optical axis points toward the ground
        centre = cam + (height_m / along) * axis if along > 0.2 else foot
        # Two in-plane directions: the optical axis projected onto the plane, and n x that.
        u = axis - (axis @ n) * n
        if np.linalg.norm(u) < 1e-6:
            u = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        v = np.cross(n, u)
        s = self.plane_size_m / 2.0
        corners = centre + s * np.array([u + v, u - v, -u - v, -u + v])
        self.recording.log(
            Paths.PLANE,
            rr.Mesh3D(
                vertex_positions=corners,
                triangle_indices=[[0, 1, 2], [0, 2, 3]],
                vertex_normals=np.tile(n, (4, 1)),
                albedo_factor=_PLANE_RGBA,
            ),
        )

    def log_ground_map(self, stamp_ns: int, points_w: np.ndarray) -> None:
        """Log a ground map (accumulated ground points), shape (N, 3), frame W, metres."""
        p = np.asarray(points_w, dtype=np.float32).reshape(-1, 3)
        self._set_time(stamp_ns)
        # Colour by height so that steps and ramps read at a glance.
        z = p[:, 2]
        span = float(np.ptp(z)) if len(z) else 0.0
        frac = (z - z.min()) / span if span > 0 else np.zeros_like(z)
        colors = (np.stack([frac, 0.4 + 0.0 * frac, 1.0 - frac], axis=1) * 255).astype(np.uint8)
        self.recording.log(Paths.MAP, rr.Points3D(p, colors=colors, radii=0.01))

    def log_trajectory(
        self,
        stamp_ns: np.ndarray,
        T_world_cam: np.ndarray,
        name: str = "odometry",
    ) -> None:
        """Log a camera trajectory as one line strip, at the time of its last pose.

        Parameters
        ----------
        stamp_ns : ndarray of int64, shape (N,)
            Pose times, ns.
        T_world_cam : ndarray, shape (N, 4, 4)
            Camera poses in W. Call once per trajectory (or sparingly: each call logs the
            whole strip).
        name : str
            Child entity under ``world/trajectory`` (``odometry``, ``truth``...).
        """
        t = _stamps(stamp_ns)
        T = np.asarray(T_world_cam, dtype=np.float64)
        if T.shape != (len(t), 4, 4):
            raise InputError(f"T_world_cam must have shape ({len(t)}, 4, 4), got {T.shape}")
        if len(t) == 0:
            return
        self._set_time(int(t[-1]))
        self.recording.log(
            Paths.trajectory(name),
            rr.LineStrips3D([T[:, :3, 3]], colors=_TRAJECTORY_RGB.get(name, (200, 200, 200)),
                            radii=0.005),
        )  # fmt: skip

    # -- time series (batched) ---------------------------------------------------------------

    def _add(self, path: str, stamps: np.ndarray, values: np.ndarray) -> None:
        buf = self._buffers.get(path)
        if buf is None:
            buf = self._buffers[path] = _SeriesBuffer(path)
        buf.add(stamps, values)
        if buf.n >= self.flush_samples:
            buf.send(self.recording)
        if time.monotonic() - self._last_send > self.flush_interval_s:
            self.flush()

    def log_imu(
        self,
        stamp_ns: np.ndarray,
        gyro: np.ndarray,
        accel: np.ndarray,
        quat_xyzw: np.ndarray | None = None,
    ) -> None:
        """Log IMU samples (batched).

        Parameters
        ----------
        stamp_ns : ndarray of int64, shape (N,)
            IMU time, ns.
        gyro : ndarray, shape (N, 3)
            Angular velocity in frame S, rad/s.
        accel : ndarray, shape (N, 3)
            Specific force in frame S, m/s^2.
        quat_xyzw : ndarray, shape (N, 4), optional
            Orientation R_WS; logged as roll, pitch, yaw (extrinsic xyz Euler, degrees).
            Rows that are not finite (a sensor without orientation fusion) are skipped.
        """
        t = _stamps(stamp_ns)
        n = len(t)
        self._add(Paths.GYRO, t, _column(gyro, n, "gyro", 3))
        self._add(Paths.ACCEL, t, _column(accel, n, "accel", 3))
        if quat_xyzw is not None:
            q = _column(quat_xyzw, n, "quat_xyzw", 4)
            ok = np.all(np.isfinite(q), axis=1) & (np.linalg.norm(q, axis=1) > 0.5)
            if ok.any():
                rpy = Rotation.from_quat(q[ok]).as_euler("xyz", degrees=True)
                self._add(Paths.ORIENTATION, t[ok], rpy)

    def log_fsr(
        self,
        stamp_ns: np.ndarray,
        voltage_v: np.ndarray,
        heel_strike_ns: np.ndarray | None = None,
    ) -> None:
        """Log FSR voltage (batched) and heel-strike markers.

        Parameters
        ----------
        stamp_ns : ndarray of int64, shape (N,)
            Sample times, ns.
        voltage_v : ndarray, shape (N,)
            FSR divider voltage, V.
        heel_strike_ns : ndarray of int64, shape (M,), optional
            Heel-strike instants, ns; drawn as markers on the voltage curve.
        """
        t = _stamps(stamp_ns)
        v = _column(voltage_v, len(t), "voltage_v")
        self._add(Paths.FSR, t, v)
        if heel_strike_ns is not None:
            hs = _stamps(heel_strike_ns, "heel_strike_ns")
            if len(hs):
                at = np.interp(hs, t, v) if len(t) else np.zeros(len(hs))
                self._add(Paths.HEEL_STRIKE, hs, at)

    def log_phase(
        self,
        stamp_ns: np.ndarray,
        phase_ref: np.ndarray,
        phase_est: np.ndarray | None = None,
        phase_true: np.ndarray | None = None,
    ) -> None:
        """Log reference and estimated gait phase in [0, 1) (batched; NaN samples skipped).

        Parameters
        ----------
        stamp_ns : ndarray of int64, shape (N,)
        phase_ref : ndarray, shape (N,)
            Phase from heel strikes (NaN where undefined).
        phase_est : ndarray, shape (N,), optional
            Estimated phase.
        phase_true : ndarray, shape (N,), optional
            True phase (simulator recordings).
        """
        t = _stamps(stamp_ns)
        for path, values, name in ((Paths.PHASE_REF, phase_ref, "phase_ref"),
                                   (Paths.PHASE_EST, phase_est, "phase_est"),
                                   (Paths.PHASE_TRUE, phase_true, "phase_true")):  # fmt: skip
            if values is None:
                continue
            p = _column(values, len(t), name)
            ok = np.isfinite(p)
            if ok.any():
                self._add(path, t[ok], p[ok])

    def log_ground_series(
        self,
        stamp_ns: np.ndarray,
        incl_x_deg: np.ndarray,
        incl_y_deg: np.ndarray,
        height_m: np.ndarray,
    ) -> None:
        """Log ground inclinations about world x and y (deg) and camera height (m), batched.

        All arrays have shape (N,) (scalars are one sample); NaN samples (no plane) skipped.
        """
        t = _stamps(stamp_ns)
        for path, values, name in ((Paths.INCL_X, incl_x_deg, "incl_x_deg"),
                                   (Paths.INCL_Y, incl_y_deg, "incl_y_deg"),
                                   (Paths.HEIGHT, height_m, "height_m")):  # fmt: skip
            x = _column(values, len(t), name)
            ok = np.isfinite(x)
            if ok.any():
                self._add(path, t[ok], x[ok])

    # -- lifetime ----------------------------------------------------------------------------

    def flush(self) -> None:
        """Send every buffered series now."""
        for buf in self._buffers.values():
            buf.send(self.recording)
        self._last_send = time.monotonic()

    def close(self) -> None:
        """Send what is buffered and flush the recording's sinks (idempotent).

        The stream itself stays usable; the caller who made it decides when it ends
        (``recording.disconnect()``), since it may outlive this visualiser.
        """
        if self._closed:
            return
        self.flush()
        self.recording.flush()
        self._closed = True

    def __enter__(self) -> RerunVisualizer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
