"""process_recording on recordings of known truth: outputs, contents, partial recordings."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from tests.pipeline._make import T0_NS, Walk, depth_stamps, imu_stamps, write_walk
from vdga import ConfigError, RecordingError
from vdga.config import VdgaConfig, load_config
from vdga.conventions import GAIT_COLUMNS, GROUND_COLUMNS
from vdga.pipeline import PipelineConfig, process_recording, read_marker

WALK = Walk(duration_s=14.0)
NO_RRD = VdgaConfig().replace(pipeline=PipelineConfig(rrd=False))
FAST = VdgaConfig().replace(pipeline=PipelineConfig(rrd=False, figures=False))


def _rows(path: Path) -> tuple[list[str], list[dict]]:
    with open(path, newline="") as f:
        r = csv.DictReader(f)
        return list(r.fieldnames), list(r)


@pytest.fixture(scope="module")
def full(tmp_path_factory):
    root = tmp_path_factory.mktemp("full")
    rec, mount = write_walk(root / "walk.bag", WALK)
    out = root / "out"
    res = process_recording(rec, out, mount=mount)
    return rec, mount, out, res


def test_ground_csv_has_one_exact_row_per_depth_frame(full):
    _, _, out, _ = full
    cols, rows = _rows(out / "ground.csv")
    assert tuple(cols) == GROUND_COLUMNS
    stamps = np.array([int(r["stamp_ns"]) for r in rows], dtype=np.int64)
    np.testing.assert_array_equal(stamps, depth_stamps(WALK))  # exact integers, not floats
    t = np.array([float(r["t"]) for r in rows])
    np.testing.assert_allclose(t, (stamps - T0_NS) / 1e9, atol=1e-6)  # first message is T0
    assert {r["status"] for r in rows} == {"ok"}
    n = np.array([[float(r[k]) for k in ("nx", "ny", "nz")] for r in rows])
    err = np.degrees(np.arccos(np.clip(n @ [0.0, 0.0, 1.0], -1, 1)))
    # The camera pitches by +-8 deg; the world normal stays vertical only if the orientation
    # is interpolated at t_cam + timeshift and composed with the mount correctly.
    assert np.median(err) < 0.5 and err.max() < 1.5
    h = np.array([float(r["height"]) for r in rows])
    assert np.median(np.abs(h - WALK.height_m)) < 0.005
    for k in ("incl_x_deg", "incl_y_deg"):
        assert np.max(np.abs([float(r[k]) for r in rows])) < 1.5
    assert all(int(r["inliers"]) > 0 and float(r["ms"]) > 0 for r in rows)


def test_gait_csv_has_one_row_per_imu_sample_with_strikes_and_phase(full):
    _, _, out, _res = full
    cols, rows = _rows(out / "gait.csv")
    assert tuple(cols) == GAIT_COLUMNS
    stamps = np.array([int(r["stamp_ns"]) for r in rows], dtype=np.int64)
    np.testing.assert_array_equal(stamps, imu_stamps(WALK))
    t = np.array([float(r["t"]) for r in rows])
    # Camera clock: IMU stamps shifted back by the mount's timeshift.
    np.testing.assert_allclose(t, (stamps - T0_NS) / 1e9 - WALK.timeshift_s, atol=1e-6)
    strike_rows = np.flatnonzero([r["heel_strike"] == "1" for r in rows])
    true_strikes = T0_NS + int(WALK.timeshift_s * 1e9) + (np.arange(1, 14) * 1e9).astype(np.int64)
    assert strike_rows.size == true_strikes.size
    assert np.max(np.abs(stamps[strike_rows] - true_strikes)) <= 10_000_000  # nearest 100 Hz row
    phase_ref = np.array([float(r["phase_ref"]) if r["phase_ref"] else np.nan for r in rows])
    assert np.isnan(phase_ref[stamps < true_strikes[0]]).all()  # undefined before the first
    labelled = np.isfinite(phase_ref)
    true_phase = (((stamps - T0_NS) / 1e9 - WALK.timeshift_s) % 1.0)[labelled]
    d = (phase_ref[labelled] - true_phase + 0.5) % 1.0 - 0.5
    assert np.max(np.abs(d)) < 0.01
    phase = np.array([float(r["phase"]) if r["phase"] else np.nan for r in rows])
    assert np.isfinite(phase).sum() > 0.5 * len(rows)


def test_summary_reports_counts_truth_metrics_and_the_honest_model(full):
    _, _, out, res = full
    s = json.loads((out / "summary.json").read_text())
    assert s == json.loads(json.dumps(res.summary, default=str))
    assert s["counts"]["depth"] == len(depth_stamps(WALK))
    assert s["counts"]["frames_ok"] == len(depth_stamps(WALK))
    assert s["streams"]["imu"]["rate_hz"] == pytest.approx(100.0, rel=1e-3)
    assert s["streams"]["depth"]["gaps"] == 0
    vs = s["ground"]["vs_truth"]
    assert vs["normal_error_deg"]["median"] < 0.5
    assert vs["height_error_mm"]["median"] < 5.0
    g = s["gait"]
    assert g["heel_strikes"] == 13
    assert g["heel_strike_timing_vs_truth_ms"]["median_abs_ms"] < 10.0
    assert g["cadence_strides_per_min"] == pytest.approx(60.0, rel=0.01)
    m = g["self_trained_model"]
    assert m["train_until_s"] < m["test_from_s"] - 1.9  # a gap between the blocks
    for name in ("imu", "imu+ground"):
        honest = m["by_features"][name]["honest_pct"]
        assert honest["n"] == m["test_samples"] - honest["n_missing"]
        assert 0.0 <= honest["rmse"] <= 50.0
        assert "thesis_pct" in m["by_features"][name]
        assert m["by_features"][name]["honest_tracked_pct"]["n"] == honest["n"]
        nxt = m["by_features"][name]["next_strike_error_ms"]
        assert set(nxt) == {"0.1s_before", "0.3s_before", "0.5s_before"}
        assert all(v["n"] >= 1 for v in nxt.values())
    # The synthetic walk's gyro is not the derivative of its orientation: the long-window
    # smoother must notice and fall back to the tilt correction alone, and say so.
    assert len(s["skipped"]) == 1 and "gyro disagrees with the orientation" in s["skipped"][0]
    assert s["timing"]["frames_per_s"] > 0
    assert set(s["timing"]["ms_per_frame_by_stage"]) >= {"ground", "viz", "read"}


def test_outputs_are_complete_and_say_how_they_were_made(full):
    rec, _mount, out, res = full
    for name in ("ground.csv", "gait.csv", "summary.json", "recording.rrd", "config.yaml"):
        assert (out / name).is_file(), name
    figs = sorted(p.name for p in (out / "figures").glob("*.png"))
    assert figs == sorted(res.summary["figures"])
    assert {f[:5] for f in figs} == {"fig26", "fig27", "fig28", "fig29"}
    assert load_config(out / "config.yaml") == VdgaConfig()
    marker = read_marker(out)
    assert marker["input"]["size"] == rec.stat().st_size
    assert set(marker["outputs"]) >= {"ground.csv", "gait.csv", "summary.json", "recording.rrd"}
    assert not list(out.glob(".partial-*"))


def test_rrd_holds_the_frames_and_series(full):
    from vdga.viz import Paths, read_rrd_summary

    _, _, out, _ = full
    summary = read_rrd_summary(out / "recording.rrd")
    assert summary.has_blueprint
    rows = summary.rows
    stamps = depth_stamps(WALK)
    n = len(stamps)
    # 3-D views at most 5 Hz of sensor time (PipelineConfig.viz_frame_rate_hz).
    logged, next_ns = 0, -1
    for t in stamps:
        if t >= next_ns:
            logged, next_ns = logged + 1, t + int(1e9 / PipelineConfig().viz_frame_rate_hz)
    assert logged < n
    assert rows[Paths.DEPTH] == logged
    assert rows[Paths.CAMERA] == logged
    assert rows[Paths.FSR] == int(WALK.duration_s * WALK.fsr_hz)
    assert rows[Paths.GYRO] == int(WALK.duration_s * WALK.imu_hz)
    assert rows[Paths.HEIGHT] == n


@pytest.mark.parametrize(
    ("walk", "skipped", "present", "absent"),
    [
        (Walk(duration_s=14.0, depth=False), ["ground"], ["gait.csv"], ["ground.csv", "fig28"]),
        (Walk(duration_s=14.0, fsr=False), ["FSR"], ["ground.csv", "gait.csv"], ["fig26"]),
        (
            Walk(duration_s=14.0, imu=False),
            ["IMU", "world frame"],
            ["ground.csv", "gait.csv"],
            ["fig27"],
        ),
    ],
    ids=["no-depth", "no-fsr", "no-imu"],
)
def test_partial_recordings_yield_what_they_can(tmp_path, walk, skipped, present, absent):
    rec, mount = write_walk(tmp_path / "w.bag", walk)
    out = tmp_path / "out"
    res = process_recording(rec, out, mount=mount, config=NO_RRD)
    for word in skipped:
        assert any(word in s for s in res.skipped), (word, res.skipped)
    made = {p.name for p in out.rglob("*") if p.is_file()}
    for name in present:
        assert name in made
    for name in absent:
        assert not any(m.startswith(name) for m in made), (name, made)
    assert read_marker(out) is not None
    if not walk.imu:
        _, rows = _rows(out / "gait.csv")
        assert len(rows) == int(walk.duration_s * walk.fsr_hz)  # one row per FSR sample
        assert sum(r["heel_strike"] == "1" for r in rows) == 13
        _, grows = _rows(out / "ground.csv")
        assert all(r["nx"] == "" and r["status"] == "ok" for r in grows)  # no world frame
        assert np.median([abs(float(r["height"]) - walk.height_m) for r in grows]) < 0.005
    if not walk.fsr:
        # The IMU fallback (docs/gait.md): heel strikes from the shank gyro, one per stride
        # (1 s strides; the first contact has no swing before it), labelled from them.
        assert res.summary["gait"]["heel_strike_source"] == "imu_fallback"
        assert 12 <= res.summary["gait"]["heel_strikes"] <= 14
        assert any("heel strikes from the shank IMU" in n for n in res.summary["notes"])
        _, rows = _rows(out / "gait.csv")
        assert sum(r["phase_ref"] != "" for r in rows) > 0.7 * len(rows)
    if not walk.depth:
        s = res.summary
        by = s["gait"]["self_trained_model"]["by_features"]
        assert set(by) == {"imu"}  # IMU-only model when there is no ground


def test_topic_remap_through_the_config(tmp_path):
    from vdga.records import TopicMap

    rec, mount = write_walk(
        tmp_path / "w.bag", Walk(duration_s=3.0), topics=TopicMap(depth="/cam/depth")
    )
    res = process_recording(rec, tmp_path / "a", mount=mount, config=FAST)
    assert any("no depth frames on /depth" in s for s in res.skipped)
    cfg = FAST.replace(topics=TopicMap(depth="/cam/depth"))
    res = process_recording(rec, tmp_path / "b", mount=mount, config=cfg)
    assert res.summary["counts"]["frames_ok"] == 45


def test_gait_model_from_file_is_applied(tmp_path, full):
    from vdga.gait import GaitWalk, PhasorRegressor, fit_phase_model, save_model
    from vdga.io import open_recording

    rec, mount, _, _ = full
    with open_recording(rec) as r:
        imu = r.read_imu()
        t, v = r.read_heel_pressure()
    walk = GaitWalk("w", imu.stamp_ns, imu.gyro_rad_s, imu.accel_m_s2, imu.quat_xyzw, t, v)
    model = fit_phase_model([walk], features="imu", regressor=PhasorRegressor())
    path = save_model(tmp_path / "model.json", model)
    res = process_recording(rec, tmp_path / "out", mount=mount, config=FAST, gait_model=path)
    pm = res.summary["gait"]["phase_model"]
    assert pm["features"] == "imu"
    assert pm["vs_labels_pct"]["rmse"] < 25.0  # in-sample on a clean periodic walk
    assert "self_trained_model" not in res.summary["gait"]


def test_unreadable_inputs_raise_vdga_errors(tmp_path):
    bad = tmp_path / "bad.bag"
    bad.write_bytes(b"not a bag at all" * 10)
    with pytest.raises(RecordingError):
        process_recording(bad, tmp_path / "out")
    assert read_marker(tmp_path / "out") is None
    with pytest.raises(RecordingError, match="no such file"):
        process_recording(tmp_path / "missing.bag", tmp_path / "out2")
    with pytest.raises(ConfigError):
        process_recording(bad, tmp_path / "out3", gait_model=tmp_path / "nomodel.json", mount=None)


def test_interrupt_leaves_nothing_a_rerun_takes_as_done(tmp_path, monkeypatch):
    import dataclasses

    from vdga.ground import NormalRansacGround
    from vdga.pipeline._batch import RecordingTask, up_to_date

    rec, mount = write_walk(tmp_path / "w.bag", Walk(duration_s=4.0))
    out = tmp_path / "out"
    process_recording(rec, out, mount=mount, config=FAST)
    old = read_marker(out)
    new_cfg = FAST.replace(pipeline=dataclasses.replace(FAST.pipeline, phase_bins=20))
    calls = {"n": 0}
    real = NormalRansacGround.estimate

    def interrupted(self, *a, **k):
        calls["n"] += 1
        if calls["n"] == 30:
            raise KeyboardInterrupt
        return real(self, *a, **k)

    monkeypatch.setattr(NormalRansacGround, "estimate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        process_recording(rec, out, mount=mount, config=new_cfg)
    monkeypatch.undo()
    assert not list(out.glob(".partial-*"))
    assert read_marker(out) == old  # the old, consistent outputs stay as they were
    task = RecordingTask(rec, out, mount, new_cfg)
    assert up_to_date(task) is None  # ...but they are not this config's outputs
    # A fresh folder interrupted half-way has no marker and no outputs.
    calls["n"] = 0
    monkeypatch.setattr(NormalRansacGround, "estimate", interrupted)
    with pytest.raises(KeyboardInterrupt):
        process_recording(rec, tmp_path / "fresh", mount=mount, config=new_cfg)
    monkeypatch.undo()
    fresh = tmp_path / "fresh"  # a first run that did not finish leaves no folder at all
    assert not fresh.exists()
    process_recording(rec, out, mount=mount, config=new_cfg)
    assert up_to_date(task) is not None


def test_simulated_hallway_walk_end_to_end(sim_walk_hallway, tmp_path):
    """The simulator's walk (walls, foot, IMU fusion bias): the ground error in the camera
    frame is the estimator's; in the world it adds exactly the IMU's tilt error."""
    from scipy.spatial.transform import Rotation

    from vdga.io import open_recording

    path, sim = sim_walk_hallway
    res = process_recording(path, tmp_path / "out", mount=sim.mount, config=NO_RRD)
    s = res.summary
    vs = s["ground"]["vs_truth"]
    assert s["ground"]["ok_share"] > 0.9
    assert vs["normal_error_camera_frame_deg"]["median"] < 0.5
    assert vs["height_error_mm"]["median"] < 5.0
    assert s["gait"]["heel_strike_timing_vs_truth_ms"]["median_abs_ms"] < 10.0
    with open_recording(path) as rec:
        imu = rec.read_imu()
        t_true, T_true = rec.read_truth().imu_pose
    up = [0.0, 0.0, 1.0]
    i = np.searchsorted(t_true, imu.stamp_ns).clip(0, len(t_true) - 1)
    up_meas = Rotation.from_quat(imu.quat_xyzw).inv().apply(up)
    up_true = Rotation.from_matrix(T_true[i, :3, :3]).inv().apply(up)
    tilt_err = np.degrees(np.arccos(np.clip(np.sum(up_meas * up_true, axis=1), -1, 1)))
    assert abs(vs["normal_error_deg"]["median"] - np.median(tilt_err)) < 0.5


def test_tilt_correction_keeps_an_unbiased_imu_exact(full, tmp_path):
    """The test walk's IMU has no tilt bias: the fitted tilt is ~0 and the corrected world
    normals stay vertical (the option runs after the pass, on the complete IMU series)."""
    rec, mount, _, _ = full
    cfg = FAST.replace(pipeline=PipelineConfig(rrd=False, figures=False, tilt_correction="centred"))
    res = process_recording(rec, tmp_path / "o", mount=mount, config=cfg)
    tc = res.summary["tilt_correction"]
    assert tc["mode"] == "centred" and tc["tilt_rms_deg"] < 0.5
    assert res.summary["ground"]["vs_truth"]["normal_error_deg"]["median"] < 0.5
    _, rows = _rows(tmp_path / "o" / "ground.csv")
    assert len(rows) == len(depth_stamps(WALK))


def test_a_long_recording_in_segments_gives_the_whole_walks_rows(tmp_path):
    """A recording longer than pipeline.segment_s is processed a segment at a time: the same
    rows, stamps, statuses, heights, strikes and phase labels as in one piece, normals still
    on the true floor, a phase estimate on every labelled row, and nothing of the spilled
    series left in the output."""
    import dataclasses

    walk = Walk(duration_s=62.0)
    bag, mount = write_walk(tmp_path / "long.bag", walk)
    whole = process_recording(bag, tmp_path / "whole", mount=mount, config=FAST)
    pipe = dataclasses.replace(FAST.pipeline, segment_s=20.0, segment_margin_s=10.0)
    seg = process_recording(bag, tmp_path / "seg", mount=mount, config=FAST.replace(pipeline=pipe))
    assert any("processed in 4 segments" in n for n in seg.summary["notes"])
    assert not any("segments" in n for n in whole.summary["notes"])
    assert seg.summary["tilt_correction"]["segments"] == 4
    assert seg.summary["counts"] == whole.summary["counts"]
    _, g_whole = _rows(tmp_path / "whole" / "ground.csv")
    _, g_seg = _rows(tmp_path / "seg" / "ground.csv")
    assert len(g_seg) == len(g_whole) == len(depth_stamps(walk))
    for key in ("stamp_ns", "status", "height", "inliers"):
        assert [r[key] for r in g_seg] == [r[key] for r in g_whole]
    # True world normal (0, 0, 1) everywhere (a level floor).
    nz = np.array([float(r["nz"]) for r in g_seg if r["status"] == "ok"])
    assert nz.size > 0.9 * len(g_seg) and np.degrees(np.arccos(np.clip(nz, -1, 1))).max() < 1.0
    _, r_whole = _rows(tmp_path / "whole" / "gait.csv")
    _, r_seg = _rows(tmp_path / "seg" / "gait.csv")
    assert len(r_seg) == len(r_whole) == len(imu_stamps(walk))
    for key in ("stamp_ns", "voltage", "heel_strike", "phase_ref"):
        assert [r[key] for r in r_seg] == [r[key] for r in r_whole]
    gw, gs = whole.summary["gait"], seg.summary["gait"]
    for key in ("heel_strikes", "strides", "strides_excluded", "labelled_share", "stride_s"):
        assert gs[key] == gw[key]
    # Strikes exactly every stride_s (1 s): the phase estimate of the segmented run, trained on
    # its first segment, is as good on the rest of the walk.
    model = gs["self_trained_model"]
    assert model["trained_on"].startswith("segment 1 of 4")
    assert model["by_features"]["imu"]["honest_pct"]["median_abs"] < 3.0
    est = [r["phase"] for r in r_seg if r["phase_ref"]]
    assert sum(e != "" for e in est) > 0.95 * len(est)
    # The test FSR is a step sampled at 100 Hz: the contact lies somewhere in the 10 ms
    # before the first loaded sample, and the edge's onset is timed mid-interval (5 ms, 0.5 %
    # of a 1 s stride; the truth is written at the loaded sample).
    assert gs["phase_labels_vs_truth_pct"]["median_abs"] <= 0.5 + 1e-9
    vs = seg.summary["ground"]["vs_truth"]
    assert vs["frames_matched"] == whole.summary["ground"]["vs_truth"]["frames_matched"]
    assert vs["normal_error_deg"]["median"] < 0.5
    for out in ("whole", "seg"):
        assert not list((tmp_path / out).rglob(".spill*"))
        assert not list((tmp_path / out).rglob("*.bin"))


def test_frames_before_the_imu_are_counted_without_orientation(tmp_path):
    """An IMU that starts 2 s after the camera: the frames before it (beyond the 0.05 s
    clamp) have no world normal, and summary.json's failures count exactly those."""
    walk = Walk(duration_s=5.0, imu_from_s=2.0, truth=False)
    path, mount = write_walk(tmp_path / "late_imu.bag", walk)
    cfg = VdgaConfig().replace(pipeline=PipelineConfig(rrd=False, figures=False))
    res = process_recording(path, tmp_path / "out", mount=mount, config=cfg)
    _, rows = _rows(tmp_path / "out" / "ground.csv")
    t = np.array([float(r["t"]) for r in rows])
    no_world = np.array([r["nx"] == "" for r in rows])
    assert no_world[t < 1.9].all() and not no_world[t > 2.1].any()
    fail = res.summary["failures"]
    assert fail["frames_without_orientation"] == int(no_world.sum()) > 0
    assert fail["frames_with_exception"] == 0


def test_a_stage_failing_at_begin_surfaces_its_own_error(tmp_path, monkeypatch):
    """The stages after a failing one never began: closing them (the run's cleanup) must not
    replace the error with one of its own, and nothing is published."""
    from vdga import VdgaError
    from vdga.pipeline import TiltStage

    def boom(self, ctx):
        raise VdgaError("tilt stage: boom")

    monkeypatch.setattr(TiltStage, "begin", boom)
    path, mount = write_walk(tmp_path / "w.bag", Walk(duration_s=2.0, truth=False))
    cfg = VdgaConfig().replace(pipeline=PipelineConfig(rrd=False, figures=False))
    with pytest.raises(VdgaError, match="tilt stage: boom"):
        process_recording(path, tmp_path / "out", mount=mount, config=cfg)
    assert not (tmp_path / "out" / "summary.json").exists()
