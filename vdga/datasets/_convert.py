"""Shared sources that are recordings, written in vdga's bag format (DESIGN.md).

- ``ipol_gait``: one trial's foot IMU on ``/imu`` (no orientation: zero quaternion, the
  "no fusion" convention) and its hand-checked events on ``/events/heel_strike`` and
  ``/events/toe_off`` (``std_msgs/Header``, stamp = the event). They are reference labels
  from another instrument, not a simulator's truth, so not ``/truth/heel_strike``; ``vdga
  gait`` and ``vdga process`` label the phase from them when the recording has no FSR.
- ``alzuhiri_camimu``: the IMU log on ``/imu`` (specific force rebuilt from the logged
  gravity-free acceleration and orientation), and the ArUco camera poses beside it as
  ``<stem>.poses.tum`` (T_board_cam, the static board as the world) for ``vdga calibrate
  --poses``.
- ``slambook2_rgbd`` / ``tum_depth``: ``/cam_info``, ``/depth`` (16UC1 mm for slambook2,
  lossless; 32FC1 m for TUM's 0.2 mm steps), the colour as grayscale on ``/intensity``, and
  slambook2's poses on ``/truth/camera_pose`` (the source's reference poses).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vdga.datasets._common import DatasetError

__all__ = [
    "CONVERTIBLE",
    "EVENT_HEEL_STRIKE_TOPIC",
    "EVENT_TOE_OFF_TOPIC",
    "convert_source",
    "poses_sidecar_path",
    "read_heel_strike_events",
]

CONVERTIBLE = ("ipol_gait", "alzuhiri_camimu", "slambook2_rgbd", "tum_depth")
EVENT_HEEL_STRIKE_TOPIC = "/events/heel_strike"
EVENT_TOE_OFF_TOPIC = "/events/toe_off"
_HEADER = "std_msgs/msg/Header"
_NS = 1_000_000_000
#: Stamp of the first sample of sources without a clock (ipol's packet time starts at 0, the
#: RGB-D frames have none): 1 s, so that no stamp is the ROS "unset" time 0.
T0_NS = _NS
GRAVITY_M_S2 = 9.80665


def poses_sidecar_path(rec: str | Path) -> Path:
    """``<stem>.poses.tum`` beside a recording (camera poses of a converted source)."""
    rec = Path(rec)
    return rec.with_name(f"{rec.stem}.poses.tum")


def read_heel_strike_events(rec) -> np.ndarray | None:
    """Reference heel strikes of an open :class:`vdga.io.Recording` (``/events/heel_strike``
    header stamps, int64 ns, sorted), or None when it has none."""
    if rec.topics.get(EVENT_HEEL_STRIKE_TOPIC, ("",))[0] != _HEADER:
        return None
    t = [
        int(m.stamp.sec) * _NS + int(m.stamp.nanosec)
        for _, _, m in rec.messages([EVENT_HEEL_STRIKE_TOPIC])
    ]
    return np.sort(np.asarray(t, dtype=np.int64))


def _ipol(out: Path, root, trial: str, foot: str, storage: str) -> dict:
    from vdga.datasets._motion import load_ipol_gait
    from vdga.io import RecordingWriter

    t = load_ipol_gait(trial, foot, root)
    stamp = t.stamp_ns + T0_NS
    events = sorted(
        [(int(x) + T0_NS, EVENT_HEEL_STRIKE_TOPIC) for x in t.heel_strike_ns]
        + [(int(x) + T0_NS, EVENT_TOE_OFF_TOPIC) for x in t.toe_off_ns]
    )
    zero_q = np.zeros(4)
    with RecordingWriter(out, storage=storage, imu_frame_id=f"ipol_{foot}_foot") as w:
        ev = 0
        for i in range(stamp.size):
            while ev < len(events) and events[ev][0] <= stamp[i]:
                w.write_event(events[ev][1], events[ev][0])
                ev += 1
            w.write_imu(int(stamp[i]), zero_q, t.gyro_rad_s[i], t.accel_m_s2[i])
        for s, topic in events[ev:]:
            w.write_event(topic, s)
        counts = dict(w.counts)
    return {
        "counts": counts,
        "notes": [
            f"trial {trial}, {foot} foot (Xsens MTw on the foot, not the shank); time = packet "
            f"counter x 10 ms + {T0_NS / _NS:g} s ({t.n_lost} lost packets leave gaps)",
            "no orientation (zero quaternion); no FSR: phase labels come from "
            f"{EVENT_HEEL_STRIKE_TOPIC} (hand-checked)",
        ],
        "sidecars": [],
    }


def _alzuhiri(out: Path, root, storage: str) -> dict:
    from scipy.spatial.transform import Rotation

    from vdga.datasets._calib import load_alzuhiri_camimu
    from vdga.datasets._tum import write_tum_trajectory
    from vdga.io import RecordingWriter

    a = load_alzuhiri_camimu(root)
    ok = a.quat_ok
    q = a.quat_xyzw / np.linalg.norm(a.quat_xyzw, axis=1, keepdims=True)
    q[~ok] = (0.0, 0.0, 0.0, 1.0)
    # The log's acceleration has gravity removed; /imu carries specific force (+g up at
    # rest): f_S = a_S + R_WS^T g_W with the logged fusion orientation (R_WS, z up; its
    # increments match the gyro in the body frame).
    f = a.linear_accel_m_s2 + Rotation.from_quat(q).inv().apply([0.0, 0.0, GRAVITY_M_S2])
    q[~ok] = 0.0  # rows whose logged quaternion is far from unit: no orientation, no accel
    f[~ok] = np.nan
    with RecordingWriter(out, storage=storage) as w:
        for i in range(a.imu_stamp_ns.size):
            w.write_imu(int(a.imu_stamp_ns[i]), q[i], a.gyro_rad_s[i], f[i])
        counts = dict(w.counts)
    side = poses_sidecar_path(out)
    cam_ns = a.imu_stamp_ns[0] + np.rint(a.cam_time_s * _NS).astype(np.int64)
    write_tum_trajectory(side, cam_ns, a.T_board_cam)
    return {
        "counts": counts,
        "notes": [
            "IMU time = the log's wall clock (ns since midnight); camera time = frame / 15 s "
            "from the first IMU row (their true offset is unknown: calibrate with "
            "--max-timeshift 8; the author's pairing puts frame 0 at IMU row 67, ~4.47 s)",
            f"{int((~ok).sum())} IMU rows with a logged quaternion far from unit norm: "
            "orientation zero and accel NaN there",
            "accel = logged linear acceleration + gravity through the logged orientation",
        ],
        "sidecars": [str(side)],
    }


def _rgbd(out: Path, name: str, root, storage: str) -> dict:
    import cv2

    from vdga.datasets._rgbd import load_slambook2_rgbd, load_tum_depth
    from vdga.io import RecordingWriter

    fr = load_slambook2_rgbd(root) if name == "slambook2_rgbd" else load_tum_depth(root)
    mm = fr.depth_units_per_m == 1000.0
    with RecordingWriter(out, storage=storage) as w:
        for k in range(len(fr)):
            t = T0_NS + k * _NS
            w.write_camera_info(t, fr.camera)
            if mm:
                w.write_depth(t, fr.depth_m[k], encoding="16UC1")
            else:
                w.write_depth(t, fr.depth_m[k], encoding="32FC1")
            w.write_intensity(t, cv2.cvtColor(fr.color_bgr[k], cv2.COLOR_BGR2GRAY))
            if fr.T_world_cam is not None:
                w.write_truth_camera_pose(t, fr.T_world_cam[k])
        counts = dict(w.counts)
    sidecars = _room_sidecars(out, fr.camera)
    notes = [
        "no time stamps in the source: frames written 1 s apart from 1 s",
        "no IMU: the mount beside it holds the intrinsics and an identity T_cam_imu "
        "(a placeholder), so the ground has no gravity prior and no world normal",
        f"ground settings of a room camera 1.3-1.8 m up in {Path(sidecars[1]).name} "
        f"(vdga process {out.name} -c {Path(sidecars[1]).name})",
        "depth " + ("16UC1 mm (lossless)" if mm else "32FC1 m (TUM's 1/5000 m steps kept)"),
        "/intensity = the colour image in grayscale (not a ToF amplitude)",
    ]
    if fr.T_world_cam is not None:
        notes.append("/truth/camera_pose = the source's poses (T_W_C; world not gravity-aligned)")
    return {"counts": counts, "notes": notes, "sidecars": sidecars}


#: Ground settings for a room RGB-D camera 1.3-1.8 m above the floor (tests/ground's ROOM):
#: 3 m crop, a 5 cm band (Kinect noise at 2-3 m), the lowest of parallel planes (a table top
#: is another large horizontal plane), a 2 cm refit band.
ROOM_GROUND = {
    "crop_m": 3.0,
    "distance_threshold_m": 0.05,
    "gravity_max_tilt_deg": 45.0,
    "prefer_lowest": True,
    "refit_iterations": 2,
    "refit_distance_threshold_m": 0.02,
}


def _room_sidecars(out: Path, camera) -> list[str]:
    """``<stem>.mount.yaml`` (intrinsics, identity T_cam_imu) and ``<stem>.room.yaml``."""
    import yaml
    from scipy.spatial.transform import Rotation

    from vdga.geometry import MountCalibration
    from vdga.io import sidecar_mount_path, write_mount

    mount = sidecar_mount_path(out)
    write_mount(
        mount,
        MountCalibration.from_rotation(Rotation.identity(), np.zeros(3), 0.0, camera),
        comment="converted RGB-D source without IMU: intrinsics only, T_cam_imu a placeholder",
    )
    cfg = out.with_name(f"{out.stem}.room.yaml")
    cfg.write_text(
        "# vdga config for a room RGB-D camera (vdga convert)\n"
        + yaml.safe_dump({"ground": ROOM_GROUND}, sort_keys=False)
    )
    return [str(mount), str(cfg)]


def convert_source(
    source: str,
    out: str | Path,
    *,
    root: str | Path | None = None,
    trial: str = "1-1",
    foot: str = "right",
    storage: str = "sqlite3",
) -> dict:
    """Write a shared source as a recording (see the module docstring for each source).

    Parameters
    ----------
    source : str
        One of :data:`CONVERTIBLE`.
    out : path
        ``*.bag`` (ROS1), ``*.mcap`` or a ROS2 folder; must not exist.
    root : path, optional
        Data root or the source's folder (default :func:`shared_data_dir`).
    trial, foot : str
        ipol only: trial code and foot.
    storage : {"sqlite3", "mcap"}
        Storage of a ROS2 folder.

    Returns
    -------
    dict
        ``source``, ``out``, ``counts`` (messages per topic), ``sidecars`` (files written
        beside it), ``notes`` (what was derived or assumed).
    """
    out = Path(out)
    if source not in CONVERTIBLE:
        raise DatasetError(
            source, f"not a convertible source; expected one of {', '.join(CONVERTIBLE)}"
        )
    if source == "ipol_gait":
        res = _ipol(out, root, trial, foot, storage)
    elif source == "alzuhiri_camimu":
        res = _alzuhiri(out, root, storage)
    else:
        res = _rgbd(out, source, root, storage)
    return {"source": source, "out": str(out), **res}
