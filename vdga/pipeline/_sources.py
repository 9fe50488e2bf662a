"""Where ``vdga view`` and ``vdga live`` read records from: a recording, the simulator, a camera.

A source is a context manager whose :meth:`Source.records` yields records in time order
(:func:`parse_source` makes one from ``bag:PATH``, ``sim[:TERRAIN]`` or ``realsense``). The
streaming engine (:func:`vdga.pipeline.run_stream`) reads it on its own thread.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from vdga._errors import InputError
from vdga.geometry import MountCalibration, PinholeCamera
from vdga.records import Record, StreamKind, TopicMap

__all__ = ["BagSource", "SimSource", "Source", "parse_source"]


# -- sources -----------------------------------------------------------------------------


class Source(Protocol):
    """Where records come from. A context manager; :meth:`records` yields them in time order.

    Attributes
    ----------
    name : str
        Shown in the viewer.
    camera : PinholeCamera or None
        Intrinsics when known before the first record.
    mount : MountCalibration or None
        Camera-IMU mount (world-frame normals need it).
    series : dict
        Whole-recording series read up front (``imu``, ``fsr``, ``truth``); empty for a live
        source, whose IMU and FSR come through :meth:`records`.
    """

    name: str
    camera: PinholeCamera | None
    mount: MountCalibration | None
    series: dict[str, Any]

    def __enter__(self) -> Source: ...
    def __exit__(self, *exc: object) -> None: ...
    def records(self) -> Iterator[Record]: ...


class BagSource:
    """A recording read with :func:`vdga.io.open_recording`.

    Parameters
    ----------
    path : path
        ROS1 ``.bag``, ROS2 bag folder or ``.mcap``.
    mount : MountCalibration or path, optional
        Default: ``<stem>.mount.yaml`` beside the recording when present.
    topics : TopicMap
    preload_series : bool
        Read IMU, FSR and truth whole first (``vdga view``: heel strikes and phase labels need
        the whole FSR series) and stream only camera records; otherwise stream everything.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        mount: MountCalibration | str | Path | None = None,
        topics: TopicMap | None = None,
        preload_series: bool = False,
    ) -> None:
        self.path = Path(path)
        self.name = self.path.name
        self.topics = topics or TopicMap()
        self.preload_series = preload_series
        self._mount_arg = mount
        self.mount: MountCalibration | None = None
        self.camera: PinholeCamera | None = None
        self.series: dict[str, Any] = {}
        self._rec = None

    def __enter__(self) -> BagSource:
        from vdga.io import find_sidecar_mount, open_recording, read_mount

        mount = self._mount_arg
        if mount is None:
            mount = find_sidecar_mount(self.path)
        if mount is not None and not isinstance(mount, MountCalibration):
            mount = read_mount(mount)
        self.mount = mount
        self._rec = open_recording(self.path, topics=self.topics).__enter__()
        self.camera = self._rec.intrinsics(mount)
        if self.preload_series:
            self.series = _read_series(self._rec)
        return self

    def __exit__(self, *exc: object) -> None:
        if self._rec is not None:
            self._rec.__exit__(None, None, None)
            self._rec = None

    def records(self) -> Iterator[Record]:
        kinds = {StreamKind.DEPTH, StreamKind.INTENSITY, StreamKind.CAM_INFO}
        if not self.preload_series:
            kinds |= {StreamKind.IMU, StreamKind.HEEL_PRESSURE}
        present = {k for k in kinds if self._rec.has(k)}
        yield from self._rec.stream(present, require=False)


def _read_series(rec) -> dict[str, Any]:
    """IMU, FSR (+ heel strikes, phase labels) and truth of a recording, as arrays."""
    out: dict[str, Any] = {}
    if rec.has(StreamKind.IMU):
        imu = rec.read_imu()
        ok = imu.finite
        t = np.asarray(imu.stamp_ns, np.int64)[ok]
        order = np.argsort(t, kind="stable")
        keep = order[np.concatenate([[True], np.diff(t[order]) > 0])] if t.size else order
        out["imu"] = (t[keep], imu.gyro_rad_s[ok][keep], imu.accel_m_s2[ok][keep],
                      imu.quat_xyzw[ok][keep])  # fmt: skip
    if rec.has(StreamKind.HEEL_PRESSURE):
        t, v = rec.read_heel_pressure()
        t = np.asarray(t, np.int64)
        v = np.asarray(v, np.float64)
        ok = np.isfinite(v)
        t, v = t[ok], v[ok]
        order = np.argsort(t, kind="stable")
        t, v = t[order], v[order]
        keep = np.concatenate([[True], np.diff(t) > 0]) if t.size else np.zeros(0, bool)
        out["fsr"] = (t[keep], v[keep])
    out["truth"] = rec.read_truth()
    return out


class SimSource(BagSource):
    """A walk simulated into a temporary recording, then played back (``--source sim``).

    Parameters
    ----------
    terrain : str
        Simulator preset (``level``, ``ramp:<deg>``, ``stairs``, ``clutter``, ``hallway``).
    duration_s : float
    seed : int
    """

    def __init__(
        self, *, terrain: str = "hallway", duration_s: float = 10.0, seed: int = 1, **kw: Any
    ) -> None:
        import tempfile

        self._tmp = tempfile.TemporaryDirectory(prefix="vdga-live-sim-")
        super().__init__(Path(self._tmp.name) / "sim.bag", **kw)
        self.terrain = terrain
        self.duration_s = duration_s
        self.seed = seed
        self.name = f"sim:{terrain}"

    def __enter__(self) -> SimSource:
        from vdga.sim import WalkConfig, simulate_walk

        result = simulate_walk(
            self.path,
            WalkConfig(terrain=self.terrain, duration_s=self.duration_s, seed=self.seed),
        )
        if self._mount_arg is None:
            self._mount_arg = result.mount
        super().__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        super().__exit__(*exc)
        self._tmp.cleanup()


def parse_source(spec: str, **kw: Any) -> Source:
    """A source from ``bag:PATH``, ``sim[:TERRAIN]`` or ``realsense``.

    Keyword arguments go to the source (``mount``, ``duration_s``...).
    """
    kind, _, arg = spec.partition(":")
    if kind == "bag":
        if not arg:
            raise InputError("--source bag needs a path: bag:walk.bag")
        kw.pop("duration_s", None)
        kw.pop("seed", None)
        return BagSource(arg, **kw)
    if kind == "sim":
        return SimSource(terrain=arg or "hallway", **kw)
    if kind == "realsense":
        from vdga.io._realsense import RealSenseSource

        kw.pop("duration_s", None)
        kw.pop("seed", None)
        kw.pop("preload_series", None)
        return RealSenseSource(**kw)
    raise InputError(f"unknown source {spec!r}: expected bag:PATH, sim[:TERRAIN] or realsense")
