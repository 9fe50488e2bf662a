"""Inspection of a recording for ``vdga info``: counts, rates, gaps and stamp/data problems."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from vdga._errors import RecordingError
from vdga.io._decode import DEPTH_ENCODINGS, INTENSITY_ENCODINGS, decode_camera_info, header_ns
from vdga.io._reader import Recording
from vdga.io._topics import MSGTYPES
from vdga.records import StreamKind

__all__ = ["FSR_RANGE_V", "GAP_FACTOR", "STAMP_OFFSET_WARN_S", "inspect_recording"]

#: A gap is reported when consecutive stamps are more than this many median periods apart.
GAP_FACTOR = 3.0
#: Header stamps further than this from the log time (median, seconds) are reported.
STAMP_OFFSET_WARN_S = 1.0
#: Range of the FSR divider voltage read by the device's 12-bit ADC (DESIGN.md), volts.
FSR_RANGE_V = (0.0, 3.3)

_IMAGE_KINDS = {StreamKind.DEPTH: DEPTH_ENCODINGS, StreamKind.INTENSITY: INTENSITY_ENCODINGS}


class _TopicStats:
    def __init__(self, topic: str, msgtype: str, count: int, kind: StreamKind | None) -> None:
        self.topic, self.msgtype, self.count, self.kind = topic, msgtype, count, kind
        self.log_ns = np.empty(count, dtype=np.int64)
        self.stamp_ns = np.empty(count, dtype=np.int64)
        self.n = 0
        self.stamped = False
        self.encodings: dict[str, int] = {}
        self.sizes: dict[str, int] = {}
        self.size_mismatch = 0
        self.truncated = 0
        self.nonfinite = 0
        self.out_of_range = 0
        self.camera_errors: dict[str, int] = {}
        self.vmin = np.inf
        self.vmax = -np.inf


def _stamp_stats(t: np.ndarray, t0_ns: int) -> dict[str, Any]:
    out: dict[str, Any] = {
        "first_s": None, "last_s": None, "rate_hz": None, "nominal_rate_hz": None, "median_period_s": None,
        "largest_gap_s": None, "largest_gap_at_s": None, "gap_ratio": None, "gaps": 0,
        "non_monotonic": 0, "duplicated": 0,
    }  # fmt: skip
    if t.size == 0:
        return out
    out["first_s"] = float((t[0] - t0_ns) / 1e9)
    out["last_s"] = float((t[-1] - t0_ns) / 1e9)
    if t.size < 2:
        return out
    dt = np.diff(t)
    out["non_monotonic"] = int(np.count_nonzero(dt < 0))
    out["duplicated"] = int(np.count_nonzero(dt == 0))
    pos = dt[dt > 0]
    span = int(t.max() - t.min())
    if span > 0:
        out["rate_hz"] = float((t.size - 1) / (span / 1e9))
    if pos.size:
        med = float(np.median(pos))
        i = int(np.argmax(dt))
        out["median_period_s"] = med / 1e9
        out["nominal_rate_hz"] = 1e9 / med
        out["largest_gap_s"] = float(dt[i] / 1e9)
        out["largest_gap_at_s"] = float((t[i] - t0_ns) / 1e9)
        out["gap_ratio"] = float(dt[i] / med)
        out["gaps"] = int(np.count_nonzero(dt > GAP_FACTOR * med))
    return out


def inspect_recording(
    rec: Recording, progress: Callable[[float], None] | None = None
) -> dict[str, Any]:
    """Scan a whole recording once and report what a user needs to know before processing.

    Parameters
    ----------
    rec : Recording
        An open recording.
    progress : callable, optional
        Called with the fraction of messages scanned (0..1), every few thousand messages.

    Returns
    -------
    dict
        JSON-ready: ``path``, ``format``, ``start_ns``, ``end_ns``, ``duration_s``,
        ``message_count``, ``camera`` (intrinsics or None), ``streams`` (stream name ->
        topic, present), ``topics`` (per topic: type, count, ``rate_hz`` = (count - 1) /
        stamp span, ``nominal_rate_hz`` = 1 / median period, stamps, gaps, problem counts)
        and ``warnings`` (one line each, with counts). Times ``*_s`` are seconds since
        the first message's log time; stamped topics use ``header.stamp``, others log time.

    Raises
    ------
    RecordingError
        If the file turns out corrupt or truncated while scanning.
    """
    tm = rec.topic_map
    kind_of = {tm.topic(k): k for k in StreamKind}
    stats: dict[str, _TopicStats] = {}
    warnings: list[str] = []
    for topic, (msgtype, count) in sorted(rec.topics.items()):
        kind = kind_of.get(topic)
        if kind is not None and msgtype != MSGTYPES[kind]:
            warnings.append(
                f"{topic}: type {msgtype}, expected {MSGTYPES[kind]} for the {kind.value} stream; ignored"
            )
            kind = None
        stats[topic] = _TopicStats(topic, msgtype, count, kind)
    for kind in StreamKind:
        if tm.topic(kind) not in rec.topics:
            warnings.append(
                f"no {kind.value} topic {tm.topic(kind)} ({MSGTYPES[kind]}); remap with --topic {kind.value}=/name"
            )

    camera = rec.camera
    decoded = {t for t, s in stats.items() if s.kind is not None}
    total = max(1, rec.message_count)
    done = 0
    reader = rec._check_open()
    # Device topics are deserialised (stamps, encodings, sizes); others only counted by log time.
    for topic, log_ns, msg in _scan(rec, reader, decoded):
        s = stats[topic]
        if s.n >= s.log_ns.size:  # index counts can undercount in damaged files: grow
            s.log_ns = np.resize(s.log_ns, 2 * s.n + 16)
            s.stamp_ns = np.resize(s.stamp_ns, 2 * s.n + 16)
        s.log_ns[s.n] = log_ns
        stamp = log_ns
        kind = s.kind
        if msg is not None:
            if kind is StreamKind.HEEL_PRESSURE:
                v = float(msg.data)
                if not np.isfinite(v):
                    s.nonfinite += 1
                else:
                    s.vmin, s.vmax = min(s.vmin, v), max(s.vmax, v)
                    if not FSR_RANGE_V[0] <= v <= FSR_RANGE_V[1]:
                        s.out_of_range += 1
            else:
                stamp = header_ns(msg)
                s.stamped = True
                if kind is StreamKind.IMU:
                    o, g, a = msg.orientation, msg.angular_velocity, msg.linear_acceleration
                    vals = (o.x, o.y, o.z, o.w, g.x, g.y, g.z, a.x, a.y, a.z)
                    if not np.all(np.isfinite(vals)):
                        s.nonfinite += 1
                elif kind is StreamKind.CAM_INFO:
                    try:
                        camera = decode_camera_info(msg, rec.path, topic)
                    except RecordingError as exc:
                        s.camera_errors[exc.reason] = s.camera_errors.get(exc.reason, 0) + 1
                else:
                    enc = str(msg.encoding)
                    s.encodings[enc] = s.encodings.get(enc, 0) + 1
                    size = f"{msg.width}x{msg.height}"
                    s.sizes[size] = s.sizes.get(size, 0) + 1
                    spec = DEPTH_ENCODINGS.get(enc, (INTENSITY_ENCODINGS.get(enc),))[0]
                    if spec is not None and len(msg.data) < int(msg.height) * max(
                        int(msg.step), int(msg.width) * np.dtype(spec).itemsize
                    ):
                        s.truncated += 1
                    if camera is not None and (msg.width, msg.height) != (
                        camera.width,
                        camera.height,
                    ):
                        s.size_mismatch += 1
        s.stamp_ns[s.n] = stamp
        s.n += 1
        done += 1
        if progress is not None and done % 5000 == 0:
            progress(done / total)
    if progress is not None:
        progress(1.0)

    t0 = rec.start_ns
    topics_out: dict[str, Any] = {}
    for topic, s in stats.items():
        t = s.stamp_ns[: s.n]
        st = _stamp_stats(t, t0)
        entry: dict[str, Any] = {
            "type": s.msgtype,
            "stream": s.kind.value if s.kind else None,
            "count": s.n,
            "stamps": "header" if s.stamped else "log_time",
            **st,
        }
        name = s.kind.value if s.kind else topic
        if s.kind is not None and s.n == 0:
            warnings.append(f"{topic}: no messages (the {name} stream is empty)")
        if s.stamped and s.n:
            # Unset header stamps (0) and header clocks far from the logger's are the usual
            # driver faults; both break camera-IMU alignment silently.
            zero = int(np.count_nonzero(t == 0))
            offset_s = float(np.median(t - s.log_ns[: s.n]) / 1e9)
            entry["zero_stamps"] = zero
            entry["median_stamp_minus_log_s"] = offset_s
            if zero:
                warnings.append(f"{topic}: {zero} messages with an unset (zero) header stamp")
            if abs(offset_s) > STAMP_OFFSET_WARN_S and zero < s.n:
                warnings.append(
                    f"{topic}: header stamps are {offset_s:+.3f} s from the log time (median); "
                    "is the sensor clock synchronised?"
                )
        if st["non_monotonic"]:
            warnings.append(
                f"{topic}: {st['non_monotonic']} stamps go backwards (kept in file order)"
            )
        if st["duplicated"]:
            warnings.append(f"{topic}: {st['duplicated']} duplicated stamps (kept, not dropped)")
        if st["gaps"]:
            warnings.append(
                f"{topic}: {st['gaps']} gaps longer than {GAP_FACTOR:g}x the median period "
                f"{st['median_period_s'] * 1e3:.1f} ms; largest {st['largest_gap_s']:.3f} s at "
                f"t={st['largest_gap_at_s']:.2f} s"
            )
        if s.kind in _IMAGE_KINDS:
            entry["encodings"] = s.encodings
            entry["sizes"] = s.sizes
            entry["size_mismatch"] = s.size_mismatch
            allowed = _IMAGE_KINDS[s.kind]
            bad = {e: c for e, c in s.encodings.items() if e not in allowed}
            entry["unknown_encoding"] = int(sum(bad.values()))
            if bad:
                warnings.append(
                    f"{topic}: {sum(bad.values())} {name} frames with unknown encoding(s) {sorted(bad)} "
                    f"(expected {sorted(allowed)}); reading stops at them"
                )
            entry["truncated"] = s.truncated
            if s.truncated:
                warnings.append(
                    f"{topic}: {s.truncated} {name} frames whose data is shorter than height x "
                    "step (truncated buffers); reading stops at them"
                )
            if s.size_mismatch and camera is not None:
                warnings.append(
                    f"{topic}: {s.size_mismatch} frames of size {', '.join(sorted(s.sizes))} disagree "
                    f"with camera info {camera.width}x{camera.height}; reading stops at them"
                )
        if s.kind is StreamKind.IMU:
            entry["nonfinite"] = s.nonfinite
            if s.nonfinite:
                warnings.append(
                    f"{topic}: {s.nonfinite} IMU samples with NaN/inf values (kept as read)"
                )
        if s.kind is StreamKind.HEEL_PRESSURE:
            entry["nonfinite"] = s.nonfinite
            entry["min_v"] = float(s.vmin) if np.isfinite(s.vmin) else None
            entry["max_v"] = float(s.vmax) if np.isfinite(s.vmax) else None
            entry["out_of_range"] = s.out_of_range
            if s.nonfinite:
                warnings.append(f"{topic}: {s.nonfinite} heel-pressure samples with NaN/inf (kept)")
            if s.out_of_range:
                warnings.append(
                    f"{topic}: {s.out_of_range} heel-pressure samples outside the ADC range "
                    f"{FSR_RANGE_V[0]:g}-{FSR_RANGE_V[1]:g} V (kept)"
                )
        if s.camera_errors:
            entry["invalid"] = int(sum(s.camera_errors.values()))
            for reason, c in s.camera_errors.items():
                warnings.append(f"{topic}: {c} camera info messages unusable: {reason}")
        topics_out[topic] = entry

    cam = rec.camera
    return {
        "path": str(rec.path),
        "format": rec.format,
        "start_ns": rec.start_ns,
        "end_ns": rec.end_ns,
        "duration_s": rec.duration_s,
        "message_count": rec.message_count,
        "camera": None
        if cam is None
        else {
            "width": cam.width,
            "height": cam.height,
            "fx": float(cam.fx),
            "fy": float(cam.fy),
            "cx": float(cam.cx),
            "cy": float(cam.cy),
            "dist": [float(x) for x in cam.dist],
        },
        "streams": {
            k.value: {"topic": tm.topic(k), "present": tm.topic(k) in rec.topics}
            for k in StreamKind
        },
        "topics": topics_out,
        "warnings": warnings,
    }


def _scan(rec: Recording, reader: Any, decoded: set[str]):
    """(topic, log_ns, message or None) for every message, deserialising only ``decoded``."""
    from vdga.io._reader import _mapped

    it = reader.messages()
    deserialize = reader.deserialize
    with _mapped(rec.path):
        try:
            for conn, log_ns, raw in it:
                topic = conn.topic
                yield (
                    topic,
                    int(log_ns),
                    deserialize(raw, conn.msgtype) if topic in decoded else None,
                )
        finally:
            it.close()
