"""The streaming loop: lossless playback, bounded queue with counted drops, sources."""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest

from vdga._errors import InputError
from vdga.pipeline import BagSource, DropQueue, LiveStats, parse_source, run_stream
from vdga.records import DepthFrame, ImuSample
from vdga.viz import NullVisualizer, Paths, RerunVisualizer, open_recording_stream, read_rrd_summary

from ._walk import HEIGHT_M, PITCH_DEG, T0_NS, write_walk


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    path = tmp_path_factory.mktemp("walk") / "walk.bag"
    write_walk(path, duration_s=3.0, depth_hz=15.0)
    return path


def test_drop_queue_keeps_the_newest_and_counts():
    q = DropQueue(2)
    for i in range(5):
        q.put(i, drop=True)
    assert q.drain() == [3, 4]
    assert q.dropped == 3 and q.max_depth == 2 and q.put_count == 5


def test_drop_queue_blocks_without_drop_until_consumed():
    q = DropQueue(1)
    q.put("a", drop=False)
    done = threading.Event()
    threading.Thread(target=lambda: (q.put("b", drop=False), done.set()), daemon=True).start()
    assert not done.wait(0.1)  # blocked: the queue is full
    assert q.get(timeout=1.0) == "a"
    assert done.wait(2.0)
    assert q.get(timeout=1.0) == "b" and q.dropped == 0


@pytest.mark.parametrize("size", [0, -3])
def test_drop_queue_rejects_bad_sizes(size):
    with pytest.raises(InputError, match="queue size must be >= 1"):
        DropQueue(size)


def test_view_processes_every_frame_and_fits_the_known_ground(walk, tmp_path):
    rrd = tmp_path / "view.rrd"
    rec, _ = open_recording_stream(save=rrd)
    viz = RerunVisualizer(rec)
    with BagSource(walk, preload_series=True) as src:
        assert src.mount is not None  # the sidecar walk.mount.yaml
        stats = run_stream(src, viz)
    viz.close()
    rec.disconnect()
    n_frames = 45
    assert stats.lossless and stats.frames_read == stats.frames_processed == n_frames
    assert stats.frames_dropped == 0
    assert stats.frames_ok == n_frames
    s = read_rrd_summary(rrd)
    for ent in (Paths.DEPTH, Paths.INTENSITY, Paths.CLOUD, Paths.CAMERA, Paths.PLANE):
        assert s.rows[ent] == n_frames, ent
    assert s.rows[Paths.GYRO] == s.rows[Paths.FSR] == 300
    assert s.rows[Paths.HEEL_STRIKE] == 3  # t = 0.2, 1.0, 2.0 s
    assert s.rows[Paths.trajectory("truth")] == 1
    # Known truth: level ground, camera HEIGHT_M above it.
    from vdga.viz import read_rrd_series

    _, h = read_rrd_series(rrd, Paths.HEIGHT)
    np.testing.assert_allclose(h[:, 0], HEIGHT_M, atol=0.02)
    _, ix = read_rrd_series(rrd, Paths.INCL_X)
    _, iy = read_rrd_series(rrd, Paths.INCL_Y)
    assert np.max(np.abs(ix)) < 2.0 and np.max(np.abs(iy)) < 2.0  # level: 0 deg


def test_realtime_playback_drops_frames_when_processing_is_slow(walk):
    class SlowViz(NullVisualizer):
        def log_depth(self, stamp_ns, depth_m):
            time.sleep(0.2)  # 5 frames/s of processing against 15 frames/s arriving

    with BagSource(walk) as src:
        stats = run_stream(src, SlowViz(), realtime=True, queue_frames=2, ground=False, speed=2.0)
    assert stats.frames_read == 45
    assert stats.frames_dropped > 0
    assert stats.frames_processed + stats.frames_dropped == stats.frames_read
    assert stats.max_queue_frames <= 2
    # Bounded latency: a frame waits for at most the queue plus the one in progress.
    assert stats.latency_ms_max < (2 + 1) * 200 + 300


def test_live_without_preload_streams_imu_and_fsr(walk, tmp_path):
    rrd = tmp_path / "live.rrd"
    rec, _ = open_recording_stream(save=rrd)
    viz = RerunVisualizer(rec)
    with BagSource(walk) as src:
        stats = run_stream(src, viz, max_frames=10)
    viz.close()
    rec.disconnect()
    assert stats.frames_processed == 10
    s = read_rrd_summary(rrd)
    assert s.rows[Paths.DEPTH] == 10
    assert 0 < s.rows[Paths.GYRO] <= 300  # what was read before the 10th frame
    assert Paths.HEEL_STRIKE not in s.rows  # strikes need the whole FSR series


def test_parse_source():
    assert isinstance(parse_source("bag:x.bag"), BagSource)
    with pytest.raises(InputError, match="needs a path"):
        parse_source("bag:")
    with pytest.raises(InputError, match="unknown source"):
        parse_source("kinect")


def test_stats_json_has_no_nan():
    d = LiveStats().as_dict()
    assert d["latency_ms_median"] is None and d["frames_dropped"] == 0


def test_reader_errors_reach_the_caller():
    class Broken:
        name, camera, mount, series = "broken", None, None, {}

        def records(self):
            yield ImuSample(T0_NS, np.array([0, 0, 0, 1.0]), np.zeros(3), np.zeros(3))
            raise InputError("boom in the reader")

    with pytest.raises(InputError, match="boom in the reader"):
        run_stream(Broken(), NullVisualizer(), ground=False)


def test_frames_without_camera_are_logged_raw():
    class NoCam:
        name, camera, mount, series = "nocam", None, None, {}

        def records(self):
            for k in range(3):
                yield DepthFrame(T0_NS + k, np.ones((4, 5), np.float32))

    stats = run_stream(NoCam(), NullVisualizer())
    assert stats.frames_processed == 3 and stats.frames_ok == 0
    assert PITCH_DEG > 0  # the walk module's constants are importable


def test_sim_source_streams_a_fresh_walk():
    src = parse_source("sim:level", duration_s=1.0, seed=3)
    with src:
        assert src.mount is not None and src.camera is not None
        stats = run_stream(src, NullVisualizer(), max_frames=20)
    assert stats.frames_processed == 20 and stats.frames_ok >= 15
    assert stats.samples_read > 0  # IMU/FSR streamed, not preloaded


def test_without_a_mount_the_true_pose_is_shown_as_truth_only(walk, tmp_path):
    """No mount: no orientation estimate, so no camera pose, no plane patch and no world
    inclinations; the recording's true camera pose is in the truth trajectory only (it used
    to be taken as the orientation, i.e. shown as the estimate)."""
    import shutil

    bag = tmp_path / "nomount.bag"
    shutil.copy(walk, bag)  # without the sidecar mount
    rrd = tmp_path / "view.rrd"
    rec, _ = open_recording_stream(save=rrd)
    viz = RerunVisualizer(rec)
    with BagSource(bag, preload_series=True) as src:
        assert src.mount is None
        stats = run_stream(src, viz)
    viz.close()
    rec.disconnect()
    assert stats.frames_processed == 45
    assert "world frame: no mount calibration (no world normals)" in stats.skipped
    s = read_rrd_summary(rrd)
    assert s.rows.get(Paths.CAMERA, 0) == 0 and s.rows.get(Paths.PLANE, 0) == 0
    assert s.rows[Paths.DEPTH] == 45 and s.rows[Paths.trajectory("truth")] == 1
    # No world normal without the orientation: no inclination sample is logged.
    assert s.rows.get(Paths.INCL_X, 0) == 0
