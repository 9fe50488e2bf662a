"""The one ground pass: every command gives the same rows; the recording's ends, against truth."""

from __future__ import annotations

import csv
import dataclasses

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vdga.conventions import FrameStatus
from vdga.geometry import DEFAULT_MAX_EXTRAPOLATION_S, camera_orientations
from vdga.ground import GroundPass

from ._make import R_WC, T0_NS, Walk, write_walk


def _R_true(w: Walk, t_s: np.ndarray) -> Rotation:
    return Rotation.concatenate([R_WC(w, float(t)) for t in t_s])


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    c = np.einsum("ij,ij->i", a, b) / (np.linalg.norm(a, axis=1) * np.linalg.norm(b, axis=1))
    return np.degrees(np.arccos(np.clip(c, -1.0, 1.0)))


def _read_ground_csv(path):
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))

    def num(x):
        return float(x) if x else np.nan

    return {
        "stamp_ns": np.array([int(r["stamp_ns"]) for r in rows]),
        "status": np.array([r["status"] for r in rows]),
        "normal_w": np.array([[num(r["nx"]), num(r["ny"]), num(r["nz"])] for r in rows]),
        "height_m": np.array([num(r["height"]) for r in rows]),
    }


def _close(a, b, atol):
    """Equal within atol, NaN where the other is NaN."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(a[~np.isnan(a)], b[~np.isnan(b)], rtol=0, atol=atol)


@pytest.fixture(scope="module")
def four_callers(sim_walk_level, tmp_path_factory):
    """The rows of vdga ground, vdga gait, vdga process and vdga view on one sim walk."""
    from vdga.cli._gait import load_walk
    from vdga.config import VdgaConfig
    from vdga.io import open_recording, read_mount
    from vdga.pipeline import BagSource, ground_table, process_recording, run_stream
    from vdga.viz import NullVisualizer

    path, res = sim_walk_level
    mount = read_mount(res.mount_path)
    out = {}
    # Tilt correction off: gait and live do not apply it (ground and process both do, by
    # default; compared separately below).
    with open_recording(path) as rec:
        out["ground"] = ground_table(rec, mount, tilt_correction=False)
    with open_recording(path) as rec:
        out["ground_tilt"] = ground_table(rec, mount)
    out["gait"] = load_walk(path, ground="depth").ground
    cfg = VdgaConfig()
    for name, mode in (("process", "none"), ("process_tilt", "centred")):
        pipe = dataclasses.replace(cfg.pipeline, tilt_correction=mode, rrd=False, figures=False)
        folder = tmp_path_factory.mktemp(name) / "out"
        process_recording(path, folder, mount=mount, config=dataclasses.replace(cfg, pipeline=pipe))
        out[name] = _read_ground_csv(folder / "ground.csv")

    class Capture(NullVisualizer):
        def __init__(self):
            self.rows = []

        def log_ground_series(self, stamp_ns, incl_x_deg, incl_y_deg, height_m):
            self.rows.append((stamp_ns, incl_x_deg, incl_y_deg, height_m))

        def log_plane(self, stamp_ns, normal_w, height_m, T_world_cam):
            self.planes[stamp_ns] = np.asarray(normal_w, float)

    viz = Capture()
    viz.planes = {}
    with BagSource(path, mount=mount, preload_series=True) as src:
        run_stream(src, viz)
    out["live"] = viz
    out["shift_ns"] = round(mount.timeshift_cam_imu_s * 1e9)
    return out


def test_ground_gait_process_and_view_give_the_same_rows(four_callers):
    g = four_callers["ground"]
    n = g["stamp_ns"].size
    assert n > 50 and np.mean(g["status"] == FrameStatus.OK) > 0.9
    # The sim walk's last two frames lie 0.5 and 23 ms past the IMU's last sample: inside the
    # end tolerance, so they have a world normal (every command agrees on it).
    assert np.isfinite(g["normal_w"][g["status"] == FrameStatus.OK]).all()
    # gait: the same planes, on the IMU clock.
    ga = four_callers["gait"]
    np.testing.assert_array_equal(ga.stamp_ns, g["stamp_ns"] + four_callers["shift_ns"])
    _close(ga.normal_c, g["normal_c"], 1e-12)
    _close(ga.normal_w, g["normal_w"], 1e-12)
    _close(ga.height_m, g["height_m"], 1e-12)
    # process: ground.csv (6 decimals for normals, 5 for heights).
    for name, ref in (("process", g), ("process_tilt", four_callers["ground_tilt"])):
        p = four_callers[name]
        np.testing.assert_array_equal(p["stamp_ns"], ref["stamp_ns"])
        np.testing.assert_array_equal(p["status"], ref["status"])
        _close(p["normal_w"], ref["normal_w"], 1e-6)
        _close(p["height_m"], ref["height_m"], 1e-5)
    # view: the ground series and plane normals it logs.
    live = four_callers["live"]
    np.testing.assert_array_equal([r[0] for r in live.rows], g["stamp_ns"])
    rows = np.array([r[1:] for r in live.rows], dtype=float)
    rows = np.column_stack([np.zeros(len(rows)), rows])
    _close(rows[:, 1], g["incl_x_deg"], 1e-9)
    _close(rows[:, 2], g["incl_y_deg"], 1e-9)
    _close(rows[:, 3], g["height_m"], 1e-12)
    nw = np.array([live.planes[int(t)] for t in g["stamp_ns"]])
    _close(nw, g["normal_w"], 1e-12)


def test_the_tilt_correction_changes_the_world_normals_of_ground_and_process_alike(four_callers):
    raw, corr = four_callers["ground"], four_callers["ground_tilt"]
    ok = raw["status"] == FrameStatus.OK
    # The correction is a rotation of the world normal: it moves it (the sim IMU has a
    # few degrees of tilt bias), and process applies the same one (previous test).
    moved = _angle_deg(raw["normal_w"][ok], corr["normal_w"][ok])
    assert np.median(moved) > 0.2


@pytest.fixture(scope="module")
def clipped_imu_pass(tmp_path_factory):
    """A walk of known truth whose IMU covers only camera time [1.02, 2.02] s."""
    from vdga.io import open_recording, read_mount
    from vdga.records import StreamKind

    w = Walk(duration_s=3.0)
    path, mount_path = write_walk(tmp_path_factory.mktemp("ends") / "w.bag", w)
    mount = read_mount(mount_path)
    shift = round(mount.timeshift_cam_imu_s * 1e9)
    with open_recording(path) as rec:
        imu = rec.read_imu()
        t_cam = imu.stamp_ns - shift - T0_NS
        sel = (t_cam >= 1_020_000_000) & (t_cam <= 2_020_000_000)
        gp = GroundPass(camera=rec.camera, mount=mount).run(
            rec.stream({StreamKind.DEPTH}), imu.stamp_ns[sel], imu.quat_xyzw[sel]
        )
    return w, gp


def test_ends_clamp_within_the_tolerance_and_have_no_orientation_beyond(clipped_imu_pass):
    w, gp = clipped_imu_pass
    c = gp.columns_.arrays()
    ts = (c["stamp_ns"] - T0_NS) / 1e9
    outside = np.maximum(1.02 - ts, ts - 2.02).clip(min=0.0)
    within = (outside > 0) & (outside <= DEFAULT_MAX_EXTRAPOLATION_S)
    beyond = outside > DEFAULT_MAX_EXTRAPOLATION_S
    assert within.sum() == 2 and beyond.sum() >= 20  # frames at 1.0 s and 2.067 s
    # The depth alone decides the status and the camera-frame plane, everywhere.
    assert (c["status"] == 0).all()  # index of "ok"
    n_c_true = _R_true(w, ts).inv().apply([0.0, 0.0, 1.0])
    assert _angle_deg(c["normal_c"], n_c_true).max() < 0.5
    np.testing.assert_allclose(c["height_m"], w.height_m, atol=0.01)
    # Beyond the tolerance: no orientation, NaN world normal.
    assert np.isnan(c["normal_w"][beyond]).all() and np.isnan(c["R_world_cam"][beyond]).all()
    assert gp.n_without_orientation_ == beyond.sum()
    # Inside: the true world normal (0, 0, 1) (the IMU here is exact).
    up = np.tile([0.0, 0.0, 1.0], (len(ts), 1))
    inside = outside == 0
    assert _angle_deg(c["normal_w"][inside], up[inside]).max() < 0.5
    # Within the tolerance: the nearest IMU sample's orientation; its error against the truth
    # is the camera's rotation over the clamped interval (up to 2.3 deg here: ~50 deg/s for
    # 47 ms; why the tolerance is short), nothing more.
    t_near = np.clip(ts[within], 1.02, 2.02)
    R_err = (_R_true(w, ts[within]).inv() * _R_true(w, t_near)).magnitude()
    err = _angle_deg(c["normal_w"][within], up[within])
    assert (err < np.degrees(R_err) + 0.5).all() and err.max() < 3.0
    # (the IMU is exact, so the clamped orientation is the truth at the nearest sample).
    np.testing.assert_allclose(c["R_world_cam"][within], _R_true(w, t_near).as_matrix(), atol=1e-6)


def test_camera_orientations_end_rule_and_gaps():
    from vdga.geometry import MountCalibration

    mount = MountCalibration.from_rotation(Rotation.identity(), np.zeros(3), 0.01)
    t = np.arange(0, 1_000_000_000, 10_000_000, dtype=np.int64)  # 100 Hz, 1 s
    R_ws = Rotation.from_euler("z", np.linspace(0, 90, t.size)[:, None], degrees=True)
    q = R_ws.as_quat()
    # A 0.2 s gap in the middle.
    keep = (t < 400_000_000) | (t > 600_000_000)
    shift = 10_000_000
    cam = np.array([-0.03e9 - shift, -0.07e9 - shift, 0.5e9 - shift, 0.2e9 - shift,
                    0.99e9 + 0.04e9 - shift, 0.99e9 + 0.06e9 - shift], dtype=np.int64)  # fmt: skip
    R = camera_orientations(t[keep], q[keep], cam, mount)
    ok = np.isfinite(R[:, 0, 0])
    np.testing.assert_array_equal(ok, [True, False, False, True, True, False])
    np.testing.assert_allclose(R[0], R_ws[0].as_matrix(), atol=1e-12)  # clamped to the first
    np.testing.assert_allclose(R[4], R_ws[-1].as_matrix(), atol=1e-12)  # ... and the last
    np.testing.assert_allclose(R[3], R_ws[20].as_matrix(), atol=1e-12)  # t = 0.2 s, a sample
    wide = camera_orientations(t[keep], q[keep], cam, mount, max_extrapolation_s=0.1)
    np.testing.assert_array_equal(np.isfinite(wide[:, 0, 0]), [True, True, False, True, True, True])


def test_gait_features_take_a_nan_world_normal_as_missing():
    from vdga.gait import GroundSeries, build_features

    t = np.arange(10, dtype=np.int64) * 100_000_000
    n_c = np.tile([0.0, -0.6, -0.8], (10, 1))
    n_w = np.tile([0.0, 0.0, 1.0], (10, 1))
    n_w[0] = n_w[-3:] = np.nan  # no orientation at the ends
    g = GroundSeries(t, n_c, np.full(10, 0.5), normal_w=n_w)
    ti = np.arange(100, dtype=np.int64) * 10_000_000
    X, names = build_features(ti, np.zeros((100, 3)), np.zeros((100, 3)), ground=g,
                              features="imu+ground_w")  # fmt: skip
    cols = [names.index(c) for c in ("n_w_x", "n_w_y", "n_w_z")]
    # Missing before the first world normal (t < 0.1 s), the latest one after.
    assert np.isnan(X[ti < 100_000_000][:, cols]).all()
    np.testing.assert_array_equal(
        X[ti >= 100_000_000][:, cols], np.tile([0.0, 0.0, 1.0], ((ti >= 100_000_000).sum(), 1))
    )


def test_a_second_run_gives_what_a_new_pass_gives(tmp_path):
    """run() starts afresh: same rows and counters on the same input, not accumulated."""
    from vdga.ground import GroundPass
    from vdga.io import open_recording, read_mount
    from vdga.records import StreamKind

    path, mount_path = write_walk(tmp_path / "w.bag", Walk(duration_s=1.0))
    mount = read_mount(mount_path)
    with open_recording(path) as rec:
        imu = rec.read_imu()
        gp = GroundPass(camera=rec.camera, mount=mount, random_state=3)
        first = gp.run(rec.stream({StreamKind.DEPTH}), imu.stamp_ns[:40], imu.quat_xyzw[:40])
        a = {k: np.array(v) for k, v in first.columns_.arrays().items()}
        n_a = gp.n_without_orientation_
        gp.run(rec.stream({StreamKind.DEPTH}), imu.stamp_ns[:40], imu.quat_xyzw[:40])
    b = gp.columns_.arrays()
    assert n_a > 0 and gp.n_without_orientation_ == n_a
    for k in ("normal_c", "height_m", "normal_w"):
        np.testing.assert_array_equal(a[k], b[k])
