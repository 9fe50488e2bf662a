"""Bad recordings: each gives a one-line RecordingError naming file/topic/expectation, or is
passed on unchanged (and counted by ``inspect_recording``) where processing can go on."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from tests.io import _raw
from vdga._errors import RecordingError
from vdga.geometry import PinholeCamera
from vdga.io import RecordingWriter, open_recording
from vdga.io._inspect import inspect_recording
from vdga.records import DepthFrame, StreamKind, TopicMap

T0 = _raw.T0
W, H = 16, 12
CAM = PinholeCamera(W, H, 20.0, 20.0, 7.5, 5.5)


def _good(path, n=40, *, intensity=True):
    """A valid recording with enough data that truncation hits the middle of messages."""
    rng = np.random.default_rng(3)
    with RecordingWriter(path, storage="sqlite3") as w:
        w.write_camera_info(T0, CAM)
        for i in range(n):
            t = T0 + i * 22_222_222
            w.write_depth(t, rng.uniform(0.3, 3, (H, W)).astype(np.float32))
            if intensity:
                w.write_intensity(t, rng.integers(0, 255, (H, W), dtype=np.uint8))
            w.write_imu(t, [0, 0, 0, 1], [0, 0, 1], [0, 0, 9.81])
            w.write_heel_pressure(t, 1.0)
    return path


def _read_all(path, topics=TopicMap()):  # noqa: B008
    with open_recording(path, topics) as rec:
        return list(rec.stream())


def _one_line(exc_info, path):
    msg = str(exc_info.value)
    assert "\n" not in msg and str(path) in msg, msg
    return msg


# -- missing topic / wrong type -------------------------------------------------------------------
def test_missing_topic_names_it_and_lists_present(tmp_path):
    p = _good(tmp_path / "r.bag", n=3, intensity=False)
    with open_recording(p) as rec:
        with pytest.raises(
            RecordingError, match=r"no intensity topic /intensity .*topics present: .*/depth"
        ) as ei:
            next(rec.stream({StreamKind.DEPTH, StreamKind.INTENSITY}))
        assert ei.value.topic == "/intensity"
        _one_line(ei, p)
        # Without require, absent streams are skipped, present ones still read.
        kinds = {
            type(r) for r in rec.stream({StreamKind.DEPTH, StreamKind.INTENSITY}, require=False)
        }
        assert kinds == {DepthFrame}
    with open_recording(p, TopicMap(imu="/bno055/imu")) as rec:
        with pytest.raises(RecordingError, match=r"no imu topic /bno055/imu.*--topic imu=/name"):
            rec.read_imu()


def test_missing_heel_pressure(tmp_path):
    p = tmp_path / "r.mcap"
    with RecordingWriter(p) as w:
        w.write_imu(T0, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    with open_recording(p) as rec, pytest.raises(RecordingError, match="no heel_pressure topic"):
        rec.read_heel_pressure()


def test_wrong_message_type(tmp_path):
    p = tmp_path / "r.bag"
    with RecordingWriter(p, topics=TopicMap(heel_pressure="/depth")) as w:
        w.write_heel_pressure(T0, 1.0)
    with (
        open_recording(p) as rec,
        pytest.raises(
            RecordingError,
            match=r"\[/depth\]: topic has type std_msgs/msg/Float32, expected sensor_msgs/msg/Image",
        ),
    ):
        next(rec.stream({StreamKind.DEPTH}))


# -- image content --------------------------------------------------------------------------------
@pytest.mark.parametrize("suffix", ["r.bag", "r_ros2"])
def test_unknown_depth_encoding_raises_naming_file_topic_expected(tmp_path, suffix):
    p = tmp_path / suffix
    _raw.write_images(
        p, [{"stamp_ns": T0, "width": W, "height": H, "encoding": "rgb8", "data": bytes(W * H * 3)}]
    )
    with pytest.raises(
        RecordingError,
        match=r"\[/depth\]: depth image .* encoding 'rgb8'; expected one of \['16UC1', '32FC1'\]",
    ) as ei:
        _read_all(p)
    _one_line(ei, p)


def test_unknown_intensity_encoding(tmp_path):
    p = tmp_path / "r.bag"
    _raw.write_images(
        p,
        [{"stamp_ns": T0, "width": W, "height": H, "encoding": "bgr8", "data": bytes(W * H * 3)}],
        topic="/intensity",
    )
    with pytest.raises(
        RecordingError, match=r"encoding 'bgr8'; expected one of \['mono16', 'mono8'\]"
    ):
        _read_all(p)


@pytest.mark.parametrize("suffix", ["r.bag", "r_ros2"])
def test_big_endian_and_row_padding_are_honoured(tmp_path, suffix):
    mm = np.arange(1, W * H + 1, dtype=np.uint16).reshape(H, W) * 7
    mm[0, 0] = 0
    m32 = (np.arange(W * H, dtype=np.float32).reshape(H, W) + 1) / 100
    pad = np.zeros((H, 6), np.uint8)
    padded = np.hstack([mm.astype("<u2").view(np.uint8), pad])  # step = 2W + 6
    frames = [
        {"stamp_ns": T0, "width": W, "height": H, "encoding": "16UC1", "is_bigendian": 1,
         "data": mm.astype(">u2").tobytes()},
        {"stamp_ns": T0 + 1, "width": W, "height": H, "encoding": "32FC1", "is_bigendian": 1,
         "data": m32.astype(">f4").tobytes()},
        {"stamp_ns": T0 + 2, "width": W, "height": H, "encoding": "16UC1", "step": 2 * W + 6,
         "data": padded.tobytes()},
    ]  # fmt: skip
    p = tmp_path / suffix
    _raw.write_images(p, frames)
    a, b, c = _read_all(p)
    want = np.where(mm > 0, mm.astype(np.float32) / np.float32(1000), np.nan)
    np.testing.assert_array_equal(a.depth_m, want)
    np.testing.assert_array_equal(b.depth_m, m32)
    np.testing.assert_array_equal(c.depth_m, want)


def test_truncated_image_buffer(tmp_path):
    p = tmp_path / "r.bag"
    _raw.write_images(
        p,
        [
            {
                "stamp_ns": T0,
                "width": W,
                "height": H,
                "encoding": "16UC1",
                "step": 2 * W,
                "data": bytes(10),
            }
        ],
    )
    with pytest.raises(
        RecordingError, match=r"truncated: 10 bytes for 16x12 16UC1 with step 32 \(expected 384\)"
    ):
        _read_all(p)


def test_32fc1_invalid_values_become_nan(tmp_path):
    d = np.array([[0.0, -1.0, np.inf, np.nan, 1.25, 3.0]], np.float32)
    p = tmp_path / "r.bag"
    _raw.write_images(
        p, [{"stamp_ns": T0, "width": 6, "height": 1, "encoding": "32FC1", "data": d.tobytes()}]
    )
    (f,) = _read_all(p)
    np.testing.assert_array_equal(f.depth_m, [[np.nan, np.nan, np.nan, np.nan, 1.25, 3.0]])


@pytest.mark.parametrize("name", ["r.bag", "r.mcap", "r_ros2"])
def test_image_size_disagreeing_with_camera_info(tmp_path, name):
    p = tmp_path / name
    with RecordingWriter(p) as w:
        w.write_camera_info(T0, CAM)
        w.write_depth(T0, np.ones((H, W), np.float32))
        w.write_depth(T0 + 1, np.ones((H // 2, W // 2), np.float32))
    with pytest.raises(
        RecordingError,
        match=r"depth image at stamp \d+ ns is 8x6 but camera info /cam_info says 16x12",
    ) as ei:
        _read_all(p)
    _one_line(ei, p)
    with open_recording(p) as rec:
        assert len(list(rec.stream(check_camera=False))) == 3  # opt-out reads all
        rep = inspect_recording(rec)
    assert rep["topics"]["/depth"]["size_mismatch"] == 1
    assert any("1 frames of size" in w and "16x12" in w for w in rep["warnings"])


@pytest.mark.parametrize(
    ("K", "D", "model", "match"),
    [
        (np.zeros(9), np.zeros(5), "plumb_bob", "no usable intrinsics"),
        (np.array([20, 0, 7.5, 0, 20, 5.5, 0, 0, 1.0]), np.zeros(4), "equidistant", "distortion model 'equidistant'; expected plumb_bob"),
        (np.array([20, 0, 7.5, 0, 20, 5.5, 0, 0, 1.0]), np.zeros(8), "plumb_bob", "8 distortion coefficients; expected 4 or 5"),
    ],
)  # fmt: skip
def test_unusable_camera_info(tmp_path, K, D, model, match):
    p = tmp_path / "r.bag"
    _raw.write_camera_info(p, K=K, D=D, model=model)
    with open_recording(p) as rec:
        assert rec.camera is None and match in rec.camera_error
        assert len(rec.read_imu()) == 1  # the rest of the recording stays readable
        with pytest.raises(RecordingError, match=match):
            list(rec.stream({StreamKind.CAM_INFO}))
        rep = inspect_recording(rec)
    assert any(match in w for w in rep["warnings"])


# -- stamps and values that are kept and counted ----------------------------------------------------
def test_non_monotonic_and_duplicated_stamps_are_kept_and_counted(tmp_path):
    p = tmp_path / "r.bag"
    header_ms = [0, 10, 10, 5, 20, 30]
    with RecordingWriter(p) as w:
        for i, ms in enumerate(header_ms):
            log = T0 + i * 10_000_000
            w.write_depth(T0 + ms * 1_000_000, np.ones((H, W), np.float32), log_ns=log)
            w.write_imu(T0 + ms * 1_000_000, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81], log_ns=log)
    with open_recording(p) as rec:
        stamps = [f.stamp_ns for f in rec.stream({StreamKind.DEPTH})]
        imu = rec.read_imu()
        rep = inspect_recording(rec)
    want = [T0 + ms * 1_000_000 for ms in header_ms]
    assert stamps == want  # file order, nothing dropped or re-sorted
    np.testing.assert_array_equal(imu.stamp_ns, want)
    d = rep["topics"]["/depth"]
    assert (d["non_monotonic"], d["duplicated"], d["count"]) == (1, 1, 6)
    assert "/depth: 1 stamps go backwards (kept in file order)" in rep["warnings"]
    assert "/depth: 1 duplicated stamps (kept, not dropped)" in rep["warnings"]


def test_nan_and_inf_imu_samples_are_kept_and_counted(tmp_path):
    p = tmp_path / "r.mcap"
    with RecordingWriter(p) as w:
        w.write_imu(T0, [0, 0, 0, 1], [0, 0, 1], [0, 0, 9.81])
        w.write_imu(T0 + 10_000_000, [0, 0, 0, 1], [np.nan, 0, 1], [0, 0, 9.81])
        w.write_imu(T0 + 20_000_000, [0, 0, 0, 1], [0, 0, 1], [0, np.inf, 9.81])
    with open_recording(p) as rec:
        imu = rec.read_imu()
        rep = inspect_recording(rec)
    assert len(imu) == 3
    np.testing.assert_array_equal(imu.finite, [True, False, False])
    assert np.isnan(imu.gyro_rad_s[1, 0]) and np.isinf(imu.accel_m_s2[2, 1])
    assert rep["topics"]["/imu"]["nonfinite"] == 2
    assert "/imu: 2 IMU samples with NaN/inf values (kept as read)" in rep["warnings"]


def test_gaps_are_reported_against_median_period(tmp_path):
    p = tmp_path / "r.bag"
    with RecordingWriter(p) as w:
        for i in [*range(10), *range(30, 40)]:  # 100 Hz with a 0.21 s hole
            w.write_imu(T0 + i * 10_000_000, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81])
    with open_recording(p) as rec:
        t = inspect_recording(rec)["topics"]["/imu"]
    assert t["gaps"] == 1
    assert t["largest_gap_s"] == pytest.approx(0.21)
    assert t["gap_ratio"] == pytest.approx(21.0)
    assert t["median_period_s"] == pytest.approx(0.01)
    assert t["largest_gap_at_s"] == pytest.approx(0.09)


# -- unreadable files: one-line errors --------------------------------------------------------------
@pytest.mark.parametrize("name", ["e.bag", "e.mcap", "e_ros2"])
def test_empty_recording(tmp_path, name):
    p = tmp_path / name
    with RecordingWriter(p):
        pass
    with pytest.raises(RecordingError, match="recording is empty \\(no messages\\)") as ei:
        open_recording(p)
    _one_line(ei, p)


def _truncate(path, frac):
    f = path if path.is_file() else next(path.glob("*.db3"))
    data = f.read_bytes()
    f.write_bytes(data[: int(len(data) * frac)])


@pytest.mark.parametrize("name", ["r.bag", "r.mcap", "r_ros2"])
@pytest.mark.parametrize("frac", [0.5, 0.97])
def test_truncated_recording(tmp_path, name, frac):
    p = _good(tmp_path / name)
    _truncate(p, frac)
    with pytest.raises(RecordingError, match=r"truncated|corrupt") as ei:
        _read_all(p)
    _one_line(ei, p)


def test_truncated_ros1_bag_says_reindex(tmp_path):
    p = _good(tmp_path / "r.bag")
    _truncate(p, 0.8)
    with pytest.raises(RecordingError, match=r"index is missing/damaged.*rosbag reindex"):
        open_recording(p)


@pytest.mark.parametrize("name", ["r.bag", "r.mcap", "r_ros2"])
def test_garbage_after_the_magic(tmp_path, name):
    p = _good(tmp_path / name, n=5)
    f = p if p.is_file() else next(p.glob("*.db3"))
    data = f.read_bytes()
    rng = np.random.default_rng(0)
    f.write_bytes(data[:16] + rng.integers(0, 256, len(data) - 16, dtype=np.uint8).tobytes())
    with pytest.raises(RecordingError, match=r"truncated|corrupt|damaged") as ei:
        _read_all(p)
    _one_line(ei, p)


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [
        ("notes.bag", b"hello, this is text\n", "named \\*.bag but its content is a text file"),
        ("img.png", b"\x89PNG\r\n\x1a\n" + bytes(64), "file is a PNG image \\(suffix '.png'\\)"),
        (
            "img.bag",
            b"\x89PNG\r\n\x1a\n" + bytes(64),
            "named \\*.bag but its content is a PNG image",
        ),
        ("zero.bag", b"", "file is empty"),
        ("data.csv", b"t,v\n0,1\n", "file is a text file"),
        (
            "rand.mcap",
            bytes(range(200, 256)) * 4,
            "named \\*.mcap but its content is not a recording",
        ),
    ],
)
def test_wrong_file_type(tmp_path, name, content, match):
    p = tmp_path / name
    p.write_bytes(content)
    with pytest.raises(RecordingError, match=match) as ei:
        open_recording(p)
    assert "expected a ROS1 .bag" in _one_line(ei, p) or "empty" in str(ei.value)


def test_wrong_suffix_for_real_content(tmp_path):
    p = _good(tmp_path / "r.bag", n=2)
    q = tmp_path / "r.mcap"
    shutil.copy(p, q)
    with pytest.raises(
        RecordingError, match=r"content is ros1 but its name ends in '\.mcap'; rename it to \*\.bag"
    ):
        open_recording(q)


def test_missing_path_and_plain_folder(tmp_path):
    with pytest.raises(RecordingError, match="no such file or folder"):
        open_recording(tmp_path / "nope.bag")
    (tmp_path / "folder").mkdir()
    with pytest.raises(RecordingError, match=r"no metadata\.yaml, so it is not a ROS2 bag"):
        open_recording(tmp_path / "folder")


def test_ros2_folder_missing_its_storage_file(tmp_path):
    p = _good(tmp_path / "r_ros2", n=2)
    next(p.glob("*.db3")).unlink()
    with pytest.raises(RecordingError, match="r_ros2"):
        open_recording(p)


def test_closed_recording(tmp_path):
    p = _good(tmp_path / "r.bag", n=2)
    with open_recording(p) as rec:
        pass
    with pytest.raises(RecordingError, match="closed"):
        rec.read_imu()


@pytest.mark.parametrize("name", ["r.bag", "r.mcap", "r_ros2"])
def test_fuzzed_files_never_leak_other_exceptions(tmp_path, name):
    """Truncations and byte flips anywhere: every failure is a one-line RecordingError."""
    src = _good(tmp_path / ("src_" + name), n=8)
    f = src if src.is_file() else next(src.glob("*.db3"))
    data = f.read_bytes()
    rng = np.random.default_rng(11)
    cases = [data[:k] for k in rng.integers(1, len(data), 12)]
    for k in rng.integers(0, len(data) - 8, 24):
        b = bytearray(data)
        b[k : k + 8] = bytes(x ^ 0xFF for x in b[k : k + 8])
        cases.append(bytes(b))
    failures = 0
    for i, content in enumerate(cases):
        q = tmp_path / f"case{i}_{name}"
        if src.is_dir():
            shutil.copytree(src, q)
            (q / f.name).write_bytes(content)
        else:
            q.write_bytes(content)
        try:
            with open_recording(q) as rec:
                list(rec.stream())
                rec.read_imu()
                inspect_recording(rec)
        except RecordingError as exc:
            failures += 1
            assert "\n" not in str(exc) and str(q) in str(exc)
    assert failures >= 12  # at least every truncation is detected


def test_unset_and_offset_header_stamps_and_fsr_range_are_reported(tmp_path):
    p = tmp_path / "r.bag"
    with RecordingWriter(p) as w:
        for i in range(5):
            log = T0 + i * 10_000_000
            # IMU clock 2.5 s ahead of the logger; the first depth frame's stamp is unset.
            w.write_imu(log + 2_500_000_000, [0, 0, 0, 1], [0, 0, 0], [0, 0, 9.81], log_ns=log)
            w.write_depth(0 if i == 0 else log, np.ones((H, W), np.float32), log_ns=log)
            w.write_heel_pressure(log, 5.0 if i == 2 else 1.0)
    with open_recording(p) as rec:
        rep = inspect_recording(rec)
    imu, depth, fsr = (rep["topics"][t] for t in ("/imu", "/depth", "/heel_pressure"))
    assert imu["median_stamp_minus_log_s"] == pytest.approx(2.5)
    assert imu["zero_stamps"] == 0 and depth["zero_stamps"] == 1
    assert depth["median_stamp_minus_log_s"] == 0.0
    assert fsr["out_of_range"] == 1 and fsr["max_v"] == 5.0
    assert (
        "/imu: header stamps are +2.500 s from the log time (median); is the sensor clock synchronised?"
        in rep["warnings"]
    )
    assert "/depth: 1 messages with an unset (zero) header stamp" in rep["warnings"]
    assert (
        "/heel_pressure: 1 heel-pressure samples outside the ADC range 0-3.3 V (kept)"
        in rep["warnings"]
    )
    assert not any(w.startswith("/depth: header stamps are") for w in rep["warnings"])
