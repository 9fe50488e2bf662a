"""What RecordingWriter writes, open_recording returns exactly, in every format."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vdga.geometry import PinholeCamera
from vdga.io import RecordingWriter, open_recording
from vdga.records import (
    CameraInfo,
    DepthFrame,
    HeelPressureSample,
    ImuSample,
    IntensityFrame,
    StreamKind,
    TopicMap,
)

T0 = 1_700_000_000_123_456_789  # epoch-sized stamps with odd nanoseconds
W, H = 32, 24
FORMATS = [
    ("rec.bag", "sqlite3"),
    ("rec_sqlite3", "sqlite3"),
    ("rec_mcapdir", "mcap"),
    ("rec.mcap", "sqlite3"),
]


def _truth_data(rng, n):
    return {
        "cam_T": [_pose(rng) for _ in range(n)],
        "imu_T": [_pose(rng) for _ in range(n)],
        "phase": rng.random(n),
        "plane": rng.normal(size=(n, 4)),
        "visible": rng.random(n) > 0.5,
    }


def _pose(rng):
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    T[:3, 3] = rng.normal(size=3)
    return T


@pytest.fixture(scope="module", params=FORMATS, ids=[f[0] for f in FORMATS])
def written(request, tmp_path_factory):
    """A recording of every stream with known random content, and that content."""
    name, storage = request.param
    path = tmp_path_factory.mktemp("rt") / name
    rng = np.random.default_rng(42)
    n = 12
    cams = [
        PinholeCamera(W, H, 30.5, 31.25, 15.5, 11.75, (0.1, -0.02, 0.001, -0.002)),  # D of 4
        PinholeCamera(W, H, 29.0, 29.5, 16.0, 12.0, (0.2, -0.1, 0.003, 0.004, 0.05)),  # D of 5
    ]
    stamps = T0 + np.cumsum(rng.integers(10_000_000, 30_000_000, size=n))
    mm = rng.integers(0, 5000, size=(n, H, W)).astype(np.uint16)  # 0 = invalid
    depth_16 = np.where(mm > 0, mm.astype(np.float32) / np.float32(1000), np.float32(np.nan))
    depth_32 = rng.uniform(0.2, 4.0, size=(n, H, W)).astype(np.float32)
    depth_32[rng.random((n, H, W)) < 0.1] = np.nan
    inten8 = rng.integers(0, 256, size=(n, H, W), dtype=np.uint8)
    inten16 = rng.integers(0, 65536, size=(n, H, W), dtype=np.uint16)
    quat = Rotation.random(n, random_state=rng).as_quat()
    gyro = rng.normal(size=(n, 3))
    accel = rng.normal(size=(n, 3)) * 9.8
    volts = rng.uniform(0, 3.3, size=n)
    truth = _truth_data(rng, n)
    strikes = stamps[::4] + 1
    with RecordingWriter(path, storage=storage) as w:
        for i in range(n):
            t = int(stamps[i])
            if i in (0, n // 2):
                w.write_camera_info(t, cams[0 if i == 0 else 1])
            w.write_depth(
                t,
                depth_16[i] if i % 2 == 0 else depth_32[i],
                encoding="16UC1" if i % 2 == 0 else "32FC1",
            )
            w.write_intensity(t, inten8[i] if i % 2 == 0 else inten16[i])
            w.write_imu(t, quat[i], gyro[i], accel[i])
            w.write_heel_pressure(t, volts[i])
            w.write_truth_camera_pose(t, truth["cam_T"][i])
            w.write_truth_imu_pose(t, truth["imu_T"][i])
            w.write_truth_gait_phase(t, truth["phase"][i])
            if i % 4 == 0:
                w.write_truth_heel_strike(int(strikes[i // 4]))
            w.write_truth_ground_plane(t, truth["plane"][i])
            w.write_truth_ground_visible(t, bool(truth["visible"][i]))
    exp = dict(
        n=n, cams=cams, stamps=stamps, depth_16=depth_16, depth_32=depth_32, inten8=inten8,
        inten16=inten16, quat=quat, gyro=gyro, accel=accel, volts=volts, truth=truth, strikes=strikes,
    )  # fmt: skip
    return path, exp


def test_summary(written):
    path, e = written
    with open_recording(path) as rec:
        n = e["n"]
        assert rec.topics["/depth"] == ("sensor_msgs/msg/Image", n)
        assert rec.topics["/cam_info"] == ("sensor_msgs/msg/CameraInfo", 2)
        assert rec.topics["/imu"][1] == n
        assert rec.topics["/truth/heel_strike"] == ("std_msgs/msg/Header", 3)
        assert rec.camera == e["cams"][0]  # first camera info, D of length 4 kept
        assert rec.start_ns == int(e["strikes"][0]) - 1
        assert rec.end_ns == int(e["stamps"][-1])


def test_stream_returns_exactly_what_was_written(written):
    path, e = written
    with open_recording(path) as rec:
        recs = list(rec.stream())
    depth = [r for r in recs if isinstance(r, DepthFrame)]
    inten = [r for r in recs if isinstance(r, IntensityFrame)]
    imu = [r for r in recs if isinstance(r, ImuSample)]
    fsr = [r for r in recs if isinstance(r, HeelPressureSample)]
    info = [r for r in recs if isinstance(r, CameraInfo)]
    assert [r.stamp_ns for r in depth] == e["stamps"].tolist()
    for i, f in enumerate(depth):
        want = e["depth_16"][i] if i % 2 == 0 else e["depth_32"][i]
        assert f.depth_m.dtype == np.float32 and f.depth_m.shape == (H, W)
        np.testing.assert_array_equal(f.depth_m, want)  # NaN positions equal too
    for i, f in enumerate(inten):
        want = e["inten8"][i] if i % 2 == 0 else e["inten16"][i]
        assert f.intensity.dtype == want.dtype
        np.testing.assert_array_equal(f.intensity, want)
    assert [c.camera for c in info] == e["cams"]
    assert info[1].camera.dist == e["cams"][1].dist  # D of length 5 kept
    np.testing.assert_array_equal(np.array([s.quat_xyzw for s in imu]), e["quat"])
    np.testing.assert_array_equal(np.array([s.gyro_rad_s for s in imu]), e["gyro"])
    np.testing.assert_array_equal(np.array([s.accel_m_s2 for s in imu]), e["accel"])
    # Float32 on the wire: volts come back at float32 precision, with log-time stamps.
    np.testing.assert_array_equal([s.voltage_v for s in fsr], e["volts"].astype(np.float32))
    assert [s.stamp_ns for s in fsr] == e["stamps"].tolist()
    log_order = [r.stamp_ns for r in recs]
    assert log_order == sorted(log_order)


def test_read_imu_and_heel_pressure(written):
    path, e = written
    with open_recording(path) as rec:
        imu = rec.read_imu()
        t, v = rec.read_heel_pressure()
    assert imu.stamp_ns.dtype == np.int64
    np.testing.assert_array_equal(imu.stamp_ns, e["stamps"])
    np.testing.assert_array_equal(imu.quat_xyzw, e["quat"])
    np.testing.assert_array_equal(imu.gyro_rad_s, e["gyro"])
    np.testing.assert_array_equal(imu.accel_m_s2, e["accel"])
    assert imu.finite.all() and len(imu) == e["n"]
    np.testing.assert_array_equal(t, e["stamps"])
    np.testing.assert_array_equal(v, e["volts"].astype(np.float32).astype(np.float64))


def test_read_truth(written):
    path, e = written
    with open_recording(path) as rec:
        tr = rec.read_truth()
    tt = e["truth"]
    ts, T = tr.camera_pose
    np.testing.assert_array_equal(ts, e["stamps"])
    np.testing.assert_allclose(T, np.array(tt["cam_T"]), atol=1e-12)  # via a quaternion
    np.testing.assert_allclose(tr.imu_pose.values, np.array(tt["imu_T"]), atol=1e-12)
    np.testing.assert_array_equal(tr.gait_phase.values, tt["phase"])
    np.testing.assert_array_equal(tr.gait_phase.stamp_ns, e["stamps"])
    np.testing.assert_array_equal(tr.heel_strike_ns, e["strikes"])
    np.testing.assert_array_equal(tr.ground_plane.values, tt["plane"])
    np.testing.assert_array_equal(tr.ground_visible.values, tt["visible"])
    assert tr.ground_visible.values.dtype == bool


def test_stream_subset_and_order(written):
    path, e = written
    with open_recording(path) as rec:
        kinds = [type(r) for r in rec.stream({StreamKind.IMU, StreamKind.HEEL_PRESSURE})]
    assert kinds == [ImuSample, HeelPressureSample] * e["n"]


def test_truth_absent_is_none(tmp_path):
    p = tmp_path / "plain.bag"
    with RecordingWriter(p) as w:
        w.write_imu(T0, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    with open_recording(p) as rec:
        tr = rec.read_truth()
        assert rec.camera is None
    assert tr.camera_pose is None and tr.heel_strike_ns is None and tr.ground_visible is None


def test_remapped_topics_roundtrip(tmp_path):
    tm = TopicMap(depth="/camera/depth/image_raw", imu="/bno055/imu")
    p = tmp_path / "remap.mcap"
    d = np.full((H, W), 1.5, np.float32)
    with RecordingWriter(p, topics=tm) as w:
        w.write_depth(T0, d)
        w.write_imu(T0, [0, 0, 0, 1], [0, 0, 1], [0, 0, 9.81])
    with open_recording(p, tm) as rec:
        assert set(rec.topics) == {"/camera/depth/image_raw", "/bno055/imu"}
        (f,) = list(rec.stream({StreamKind.DEPTH}))
        np.testing.assert_array_equal(f.depth_m, d)
        np.testing.assert_array_equal(rec.read_imu().gyro_rad_s, [[0, 0, 1]])


def test_writer_never_overwrites_and_cleans_up_on_error(tmp_path):
    from vdga._errors import RecordingError

    p = tmp_path / "x.bag"
    p.write_text("precious")
    with pytest.raises(RecordingError, match="exists already"):
        RecordingWriter(p).open()
    assert p.read_text() == "precious"
    q = tmp_path / "y.mcap"
    with pytest.raises(ZeroDivisionError), RecordingWriter(q) as w:
        w.write_imu(T0, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
        _ = 1 / 0
    assert not q.exists() and list(tmp_path.iterdir()) == [p]


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda w: w.write_depth(T0, np.ones((2, 2, 2))), "must be \\(H, W\\)"),
        (lambda w: w.write_depth(T0, np.ones((2, 2)), encoding="mono16"), "16UC1' or '32FC1"),
        (lambda w: w.write_depth(T0, np.full((2, 2), 70.0)), "65.535"),
        (lambda w: w.write_intensity(T0, np.ones((2, 2), np.float32)), "uint8 or uint16"),
        (lambda w: w.write_imu(-5, [0, 0, 0, 1], [0, 0, 0], [0, 0, 0]), "non-negative"),
    ],
)
def test_writer_rejects_bad_values(tmp_path, call, match):
    from vdga._errors import InputError

    with RecordingWriter(tmp_path / "w.bag") as w, pytest.raises(InputError, match=match):
        call(w)


@pytest.mark.parametrize(("name", "storage"), FORMATS, ids=[f[0] for f in FORMATS])
def test_reader_returns_log_time_order_even_if_written_out_of_order(tmp_path, name, storage):
    p = tmp_path / name
    logs = [5, 1, 3, 2, 4, 0]
    with RecordingWriter(p, storage=storage) as w:
        for i, k in enumerate(logs):
            w.write_imu(T0 + i, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81], log_ns=T0 + k * 1000)
            w.write_heel_pressure(T0 + k * 1000 + 1, 1.0)
    with open_recording(p) as rec:
        got = [(type(r).__name__, r.stamp_ns - T0) for r in rec.stream()]
    by_log = sorted(range(len(logs)), key=lambda i: logs[i])
    want = []
    for i in by_log:
        want += [("ImuSample", i), ("HeelPressureSample", logs[i] * 1000 + 1)]
    assert got == want
