"""RerunVisualizer writes what it is given: read the .rrd back with Rerun's own reader."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vdga._errors import InputError
from vdga.geometry import PinholeCamera
from vdga.viz import (
    SERIES_PATHS,
    NullVisualizer,
    Paths,
    RerunVisualizer,
    Visualizer,
    open_recording_stream,
    read_rrd_series,
    read_rrd_summary,
)

T0_NS = 1_700_000_000_123_456_789  # an epoch-sized stamp: float64 seconds would lose the ns
CAMERA = PinholeCamera.from_fov(32, 24, 62.0, 45.0)


def _pose(height_m: float = 0.5, pitch_deg: float = 30.0) -> np.ndarray:
    """Camera at ``height_m`` above the origin, looking north and pitched down."""
    # Optical frame C (x right, y down, z forward) into W (ENU): forward = north, down = -z.
    R_level = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    R = Rotation.from_euler("x", -pitch_deg, degrees=True).as_matrix() @ R_level
    T = np.eye(4)
    T[:3, :3] = R
    T[2, 3] = height_m
    return T


def _write(tmp_path, fn, **kw):
    path = tmp_path / "out.rrd"
    rec, setup = open_recording_stream(save=path)
    assert setup.saved_to == path and not setup.warnings
    viz = RerunVisualizer(rec, **kw)
    fn(viz)
    viz.close()
    rec.disconnect()
    return path


def test_frames_and_series_counts_and_times(tmp_path):
    n_frames, n_imu = 7, 250
    frame_ns = T0_NS + np.arange(n_frames, dtype=np.int64) * 33_333_333
    imu_ns = T0_NS + np.arange(n_imu, dtype=np.int64) * 10_000_000
    rng = np.random.default_rng(0)
    gyro = rng.normal(size=(n_imu, 3))

    def run(viz):
        viz.log_camera(CAMERA)
        for t in frame_ns:
            depth = np.full((24, 32), 1.2, np.float32)
            depth[0, :5] = np.nan
            viz.log_depth(int(t), depth)
            viz.log_intensity(int(t), np.zeros((24, 32), np.uint16))
            viz.log_camera_pose(int(t), _pose())
            viz.log_cloud(int(t), rng.normal(size=(50, 3)), rng.random(50) > 0.3)
            viz.log_plane(int(t), [0.0, 0.0, 1.0], 0.5, _pose())
        viz.log_ground_series(
            frame_ns, np.zeros(n_frames), np.ones(n_frames), np.full(n_frames, 0.5)
        )
        viz.log_imu(imu_ns, gyro, rng.normal(size=(n_imu, 3)), np.tile([0, 0, 0, 1.0], (n_imu, 1)))
        viz.log_fsr(imu_ns, np.linspace(0, 3.3, n_imu), imu_ns[[20, 120]])
        phase = (np.arange(n_imu) % 100) / 100.0
        phase_ref = phase.copy()
        phase_ref[:20] = np.nan  # undefined before the first heel strike
        viz.log_phase(imu_ns, phase_ref, phase)
        viz.log_trajectory(frame_ns, np.stack([_pose()] * n_frames))

    s = read_rrd_summary(_write(tmp_path, run))
    assert s.application_id == "vdga" and s.has_blueprint
    assert s.timelines == {"sensor_time"}  # log_time / log_tick off
    for ent in (Paths.DEPTH, Paths.INTENSITY, Paths.CAMERA, Paths.CLOUD, Paths.PLANE):
        assert s.rows[ent] == n_frames, ent
        assert s.time_range_ns[ent] == (frame_ns[0], frame_ns[-1]), ent
    for ent in (Paths.GYRO, Paths.ACCEL, Paths.ORIENTATION, Paths.FSR, Paths.PHASE_EST):
        assert s.rows[ent] == n_imu, ent
        assert s.time_range_ns[ent] == (imu_ns[0], imu_ns[-1]), ent
    assert s.rows[Paths.PHASE_REF] == n_imu - 20
    assert s.rows[Paths.HEEL_STRIKE] == 2
    for ent in (Paths.INCL_X, Paths.INCL_Y, Paths.HEIGHT):
        assert s.rows[ent] == n_frames
    assert s.rows[Paths.trajectory("odometry")] == 1
    assert "Pinhole:image_from_camera" in s.static[Paths.IMAGE]
    assert set(SERIES_PATHS) <= s.entities

    t, g = read_rrd_series(tmp_path / "out.rrd", Paths.GYRO)
    np.testing.assert_array_equal(t, imu_ns)  # exact nanoseconds survive
    np.testing.assert_allclose(g, gyro)
    t, hs = read_rrd_series(tmp_path / "out.rrd", Paths.HEEL_STRIKE)
    np.testing.assert_allclose(hs[:, 0], np.linspace(0, 3.3, n_imu)[[20, 120]])


def test_plane_patch_lies_on_the_plane_and_clears_when_missing(tmp_path):
    import rerun as rr

    T = _pose(height_m=0.6, pitch_deg=40.0)
    n_w = Rotation.from_euler("y", 10, degrees=True).apply([0.0, 0.0, 1.0])

    def run(viz):
        viz.log_plane(T0_NS, n_w, 0.6, T)
        viz.log_plane(T0_NS + 1, [np.nan] * 3, np.nan, T)

    path = _write(tmp_path, run, plane_size_m=0.8)
    s = read_rrd_summary(path)
    assert s.component_rows[(Paths.PLANE, "Mesh3D:vertex_positions")] == 1
    assert s.component_rows[(Paths.PLANE, "Clear:is_recursive")] == 1  # the no-plane frame
    verts = None
    for chunk in rr.chunk.RrdReader(path).stream():
        batch = chunk.to_record_batch()
        if (
            chunk.entity_path.lstrip("/") == Paths.PLANE
            and "Mesh3D:vertex_positions" in batch.schema.names
        ):
            col = batch.column("Mesh3D:vertex_positions").to_pylist()
            verts = np.array(next(v for v in col if v is not None))
    assert verts.shape == (4, 3)
    # Every corner satisfies n . x + h = 0 in camera coordinates, i.e. n_w.(x - cam) = -h.
    np.testing.assert_allclose((verts - T[:3, 3]) @ n_w, -0.6, atol=1e-5)
    side = np.linalg.norm(verts[0] - verts[1])
    assert side == pytest.approx(0.8, abs=1e-5)
    # Centred on the optical axis' hit point: the centroid lies on the camera's z axis ray.
    c = verts.mean(axis=0) - T[:3, 3]
    np.testing.assert_allclose(np.cross(c, T[:3, 2]), 0.0, atol=1e-5)


def test_small_calls_are_batched_until_flush(tmp_path):
    calls = []

    def run(viz):
        real = viz.recording.send_columns
        viz.recording.send_columns = lambda *a, **k: (calls.append(a[0]), real(*a, **k))
        for i in range(300):  # one sample per depth frame, as a processing loop gives them
            viz.log_ground_series(T0_NS + i, 1.0, 2.0, 0.5)
        assert calls == []  # nothing sent yet: below flush_samples and the interval
        viz.flush()
        assert sorted(calls) == sorted([Paths.INCL_X, Paths.INCL_Y, Paths.HEIGHT])

    s = read_rrd_summary(_write(tmp_path, run, flush_interval_s=1e9))
    assert s.rows[Paths.HEIGHT] == 300


def test_image_every_thins_images_only(tmp_path):
    def run(viz):
        for i in range(10):
            viz.log_depth(T0_NS + i, np.ones((4, 5), np.float32))
            viz.log_camera_pose(T0_NS + i, np.eye(4))

    s = read_rrd_summary(_write(tmp_path, run, image_every=3))
    assert s.rows[Paths.DEPTH] == 4  # frames 0, 3, 6, 9
    assert s.rows[Paths.CAMERA] == 10


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (
            lambda v: v.log_imu(np.arange(3), np.zeros((2, 3)), np.zeros((3, 3))),
            r"gyro must have shape \(3, 3\)",
        ),
        (lambda v: v.log_fsr(np.arange(3.0), np.zeros(3)), "int64 nanoseconds"),
        (lambda v: v.log_camera_pose(0, np.eye(3)), "must be 4x4"),
        (
            lambda v: v.log_cloud(0, np.zeros((4, 3)), np.ones(3, bool)),
            r"inlier_mask must have shape \(4,\)",
        ),
        (lambda v: v.log_depth(0, np.zeros(5, np.float32)), r"\(H, W\) image"),
        (lambda v: v.log_trajectory(np.arange(2), np.zeros((3, 4, 4))), r"\(2, 4, 4\)"),
    ],
)
def test_bad_inputs_raise(tmp_path, call, match):
    rec, _ = open_recording_stream()
    viz = RerunVisualizer(rec)
    with pytest.raises(InputError, match=match):
        call(viz)


def test_a_plain_saved_stream_gets_the_blueprint_too(tmp_path):
    import rerun as rr

    stream = rr.RecordingStream("vdga", recording_id="plain")  # as vdga process makes it
    stream.save(str(tmp_path / "plain.rrd"))
    viz = RerunVisualizer(stream)
    viz.log_depth(T0_NS, np.ones((4, 5), np.float32))
    viz.close()
    stream.disconnect()
    s = read_rrd_summary(tmp_path / "plain.rrd")
    assert s.has_blueprint and s.recording_id == "plain" and s.rows[Paths.DEPTH] == 1


def test_needs_a_recording_stream_not_the_global_one():
    with pytest.raises(InputError, match=r"rerun\.RecordingStream"):
        RerunVisualizer(None)


def test_null_visualizer_has_every_method_and_does_nothing():
    viz = NullVisualizer()
    assert isinstance(viz, Visualizer)
    public = {m for m in dir(RerunVisualizer) if m.startswith("log_") or m in ("flush", "close")}
    assert public <= set(dir(NullVisualizer))
    with viz:
        viz.log_imu(np.arange(3), np.zeros((3, 3)), np.zeros((3, 3)))


def test_unreadable_rrd_is_an_input_error(tmp_path):
    bad = tmp_path / "x.rrd"
    bad.write_bytes(b"not an rrd")
    with pytest.raises(InputError, match=r"not a readable \.rrd"):
        read_rrd_summary(bad)
    with pytest.raises(InputError, match=r"no such \.rrd"):
        read_rrd_summary(tmp_path / "missing.rrd")


def test_visual_rate_limit_thins_3d_views_by_sensor_time(tmp_path):
    frame_ns = T0_NS + np.round(np.arange(45) * 1e9 / 45).astype(np.int64)  # 1 s at 45 fps

    def run(viz):
        for t in frame_ns:
            viz.log_depth(int(t), np.ones((4, 5), np.float32))
            viz.log_cloud(int(t), np.zeros((3, 3)), None)
            viz.log_plane(int(t), [0.0, 0.0, 1.0], 0.5, _pose())
            viz.log_camera_pose(int(t), _pose())
            viz.log_ground_series(int(t), 0.0, 0.0, 0.5)

    s = read_rrd_summary(_write(tmp_path, run, max_visual_rate_hz=15.0))
    for ent in (Paths.DEPTH, Paths.CLOUD, Paths.PLANE):
        assert s.rows[ent] == 15, ent  # every 3rd frame
    assert s.rows[Paths.CAMERA] == 15
    assert s.rows[Paths.HEIGHT] == 45  # time series are never thinned
    with pytest.raises(InputError, match="max_visual_rate_hz must be > 0"):
        RerunVisualizer(open_recording_stream()[0], max_visual_rate_hz=0.0)
