"""A recording whose stated message counts are wrong still reads every message.

The array reads (``read_imu``, ``read_heel_pressure``, ``read_truth``) size their arrays
from the counts in the file's summary (here a ROS2 bag's metadata.yaml, edited); the
messages themselves are the truth.
"""

from __future__ import annotations

import numpy as np
import yaml
from scipy.spatial.transform import Rotation

from vdga.io import RecordingWriter, open_recording

T0 = 1_700_000_000_000_000_000
N = 150  # more than two doublings of the smallest regrown array (64 rows)
#: Stated counts: understated (0, 1, 40), right, and overstated.
STATED = {
    "/imu": 1,
    "/heel_pressure": 0,
    "/truth/camera_pose": 40,
    "/truth/gait_phase": 3 * N,
    "/truth/ground_plane": N,
    "/truth/ground_visible": 7,
    "/truth/heel_strike": 0,
}


def _write(path):
    rng = np.random.default_rng(5)
    stamps = T0 + np.cumsum(rng.integers(1_000_000, 9_000_000, size=N))
    e = dict(
        stamps=stamps,
        quat=Rotation.random(N, random_state=rng).as_quat(),
        gyro=rng.normal(size=(N, 3)),
        accel=rng.normal(size=(N, 3)),
        volts=rng.uniform(0, 3.3, size=N),
        cam_T=np.tile(np.eye(4), (N, 1, 1)),
        phase=rng.random(N),
        plane=rng.normal(size=(N, 4)),
        visible=rng.random(N) > 0.5,
        strikes=stamps[::10] + 1,
    )
    e["cam_T"][:, :3, :3] = Rotation.random(N, random_state=rng).as_matrix()
    e["cam_T"][:, :3, 3] = rng.normal(size=(N, 3))
    with RecordingWriter(path, storage="sqlite3") as w:
        for i in range(N):
            t = int(stamps[i])
            w.write_imu(t, e["quat"][i], e["gyro"][i], e["accel"][i])
            w.write_heel_pressure(t, e["volts"][i])
            w.write_truth_camera_pose(t, e["cam_T"][i])
            w.write_truth_gait_phase(t, e["phase"][i])
            w.write_truth_ground_plane(t, e["plane"][i])
            w.write_truth_ground_visible(t, bool(e["visible"][i]))
            if i % 10 == 0:
                w.write_truth_heel_strike(int(e["strikes"][i // 10]))
    meta_path = path / "metadata.yaml"
    meta = yaml.safe_load(meta_path.read_text())
    for entry in meta["rosbag2_bagfile_information"]["topics_with_message_count"]:
        entry["message_count"] = STATED[entry["topic_metadata"]["name"]]
    meta_path.write_text(yaml.safe_dump(meta))
    return e


def test_wrong_message_counts_lose_no_message(tmp_path):
    path = tmp_path / "miscounted"
    e = _write(path)
    with open_recording(path) as rec:
        # The reader sees the wrong counts (else this test would test nothing).
        assert {t: c for t, (_, c) in rec.topics.items()} == STATED
        imu = rec.read_imu()
        t, v = rec.read_heel_pressure()
        tr = rec.read_truth()
    np.testing.assert_array_equal(imu.stamp_ns, e["stamps"])
    np.testing.assert_array_equal(imu.quat_xyzw, e["quat"])
    np.testing.assert_array_equal(imu.gyro_rad_s, e["gyro"])
    np.testing.assert_array_equal(imu.accel_m_s2, e["accel"])
    np.testing.assert_array_equal(t, e["stamps"])
    np.testing.assert_array_equal(v, e["volts"].astype(np.float32).astype(np.float64))
    np.testing.assert_array_equal(tr.camera_pose.stamp_ns, e["stamps"])
    np.testing.assert_allclose(tr.camera_pose.values, e["cam_T"], atol=1e-12)
    np.testing.assert_array_equal(tr.gait_phase.stamp_ns, e["stamps"])  # overstated: trimmed
    np.testing.assert_array_equal(tr.gait_phase.values, e["phase"])
    np.testing.assert_array_equal(tr.ground_plane.values, e["plane"])
    np.testing.assert_array_equal(tr.ground_visible.values, e["visible"])
    np.testing.assert_array_equal(tr.heel_strike_ns, e["strikes"])
    # Trimmed results own their memory (no view of an oversized buffer kept alive).
    assert tr.gait_phase.values.base is None and tr.gait_phase.stamp_ns.base is None
