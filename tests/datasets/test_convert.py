"""`vdga convert` on the real sources (read back against the loaders), the converted ipol
trial through `vdga process`, and `vdga calibrate --poses` against a simulated known mount."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tests._cli import run_cli
from vdga.datasets import (
    load_alzuhiri_camimu,
    load_ipol_gait,
    load_slambook2_rgbd,
    load_tum_depth,
    read_heel_strike_events,
    read_tum_trajectory,
    write_tum_trajectory,
)
from vdga.io import RecordingWriter, open_recording, read_mount
from vdga.records import DepthFrame, StreamKind

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


def _need(name: str) -> Path:
    if not (DATA / name).is_dir():
        pytest.skip(f"shared data {name} absent at {DATA.resolve()}")
    return DATA


def test_ipol_trial_converts_and_process_labels_from_its_events(tmp_path, capsys):
    root = _need("ipol_gait")
    rec = tmp_path / "ipol_12-1.bag"
    code, _, err = run_cli(["convert", "ipol_gait", "--trial", "12-1", "-o", rec,
                              "--data", root], capsys)  # fmt: skip
    assert code == 0, err
    t = load_ipol_gait("12-1", "right", root)
    with open_recording(rec) as r:
        imu = r.read_imu()
        events = read_heel_strike_events(r)
        assert not r.has(StreamKind.HEEL_PRESSURE)
    np.testing.assert_array_equal(imu.stamp_ns, t.stamp_ns + 1_000_000_000)
    np.testing.assert_array_equal(imu.gyro_rad_s, t.gyro_rad_s)
    np.testing.assert_array_equal(imu.accel_m_s2, t.accel_m_s2)
    np.testing.assert_array_equal(events, t.heel_strike_ns + 1_000_000_000)
    # No FSR: vdga process takes the hand-checked strikes as the phase labels.
    code, _, err = run_cli(["process", rec, "-o", tmp_path / "out", "--no-rrd"], capsys)
    assert code == 0, err
    gait = json.loads((tmp_path / "out" / "summary.json").read_text())["gait"]
    assert gait["heel_strikes"] == 17 and gait["heel_strike_source"] == "/events/heel_strike"
    assert gait["strides"] == 16
    assert gait["stride_s"]["median"] == pytest.approx(1.05, abs=0.01)  # README: 1.05 s


def test_alzuhiri_converts_imu_and_poses(tmp_path, capsys):
    root = _need("alzuhiri_camimu")
    rec = tmp_path / "alz.bag"
    code, _, err = run_cli(["convert", root / "alzuhiri_camimu", "-o", rec], capsys)
    assert code == 0, err
    a = load_alzuhiri_camimu(root)
    with open_recording(rec) as r:
        imu = r.read_imu()
    np.testing.assert_array_equal(imu.stamp_ns, a.imu_stamp_ns)
    np.testing.assert_allclose(imu.gyro_rad_s, a.gyro_rad_s)
    ok = a.quat_ok
    # Specific force = logged linear acceleration + gravity: |f| ~ g (hand-held, slow; the
    # median is 9.69: the logged linear acceleration keeps ~0.1 m/s^2 against gravity).
    assert np.median(np.linalg.norm(imu.accel_m_s2[ok], axis=1)) == pytest.approx(9.81, abs=0.2)
    assert np.median(np.linalg.norm(a.linear_accel_m_s2, axis=1)) < 0.3
    assert np.isnan(imu.accel_m_s2[~ok]).all() and not np.isnan(imu.accel_m_s2[ok]).any()
    stamp, T = read_tum_trajectory(tmp_path / "alz.poses.tum")
    assert stamp.size == 648
    np.testing.assert_allclose(T, a.T_board_cam, atol=1e-8)
    assert np.median(np.diff(stamp)) == pytest.approx(1e9 / 15, abs=1)
    assert stamp[0] == a.imu_stamp_ns[0]


@pytest.mark.parametrize("source", ["slambook2_rgbd", "tum_depth"])
def test_rgbd_frames_convert_losslessly(tmp_path, capsys, source):
    root = _need(source)
    rec = tmp_path / f"{source}.mcap"
    code, _, err = run_cli(["convert", source, "-o", rec, "--data", root], capsys)
    assert code == 0, err
    fr = load_slambook2_rgbd(root) if source == "slambook2_rgbd" else load_tum_depth(root)
    with open_recording(rec) as r:
        assert r.camera == fr.camera
        depth = [f.depth_m for f in r.stream({StreamKind.DEPTH}) if isinstance(f, DepthFrame)]
        truth = r.read_truth()
    np.testing.assert_array_equal(np.stack(depth), fr.depth_m)  # mm / (1/5000 m) kept exactly
    if fr.T_world_cam is not None:
        np.testing.assert_allclose(truth.camera_pose.values, fr.T_world_cam, atol=1e-12)
    m = read_mount(tmp_path / f"{source}.mount.yaml")  # Kalibr radtan: 4 coefficients
    assert (m.camera.fx, m.camera.fy, m.camera.cx, m.camera.cy) == (
        fr.camera.fx, fr.camera.fy, fr.camera.cx, fr.camera.cy,
    )  # fmt: skip
    assert (tmp_path / f"{source}.room.yaml").is_file()


def test_convert_refuses_unknown_sources_and_existing_outputs(tmp_path, capsys):
    code, _, err = run_cli(["convert", "kitti", "-o", tmp_path / "k.bag"], capsys)
    assert code == 1 and "kitti: not a convertible source" in err and "Traceback" not in err
    (tmp_path / "x.bag").write_text("")
    code, _, err = run_cli(["convert", "tum_depth", "-o", tmp_path / "x.bag"], capsys)
    assert code == 1 and "x.bag" in err and len(err.strip().splitlines()) == 1


def test_calibrate_from_tum_poses_recovers_a_known_mount(tmp_path, capsys):
    from scipy.spatial.transform import Rotation

    from tests.calib.conftest import sequence

    seq = sequence(seed=4, duration_s=8.0)
    rec = tmp_path / "imu.bag"
    with RecordingWriter(rec) as w:
        for i in range(seq.imu_stamp_ns.size):
            w.write_imu(int(seq.imu_stamp_ns[i]), seq.quat[i], seq.gyro[i], seq.accel[i])
    # The simulator's true camera poses in its world (ENU) as an external trajectory.
    write_tum_trajectory(tmp_path / "cam.tum", seq.frame_stamp_ns, seq.pose_world_cam(seq.frame_t))
    out = tmp_path / "mount.yaml"
    code, text, err = run_cli(["calibrate", rec, "--poses", tmp_path / "cam.tum", "-o", out,
                               "--json"], capsys)  # fmt: skip
    assert code == 0, err
    s = json.loads(text)
    m = read_mount(out)
    true = seq.mount
    assert np.degrees((m.R_cam_imu.inv() * true.R_cam_imu).magnitude()) < 0.1
    assert abs(m.timeshift_cam_imu_s - true.timeshift_cam_imu_s) < 1e-3
    assert s["halves"]["rotation_diff_deg"] < 0.2
    assert abs(s["halves"]["timeshift_diff_s"]) < 2e-3
    assert s["residuals"]["gyro_mae_rad_s"] < 0.05
    assert Rotation.from_quat(s["R_cam_imu_xyzw"]).approx_equal(m.R_cam_imu, atol=1e-6)
    # One of --target / --poses is needed.
    code, text, err = run_cli(["calibrate", rec, "-o", tmp_path / "m2.yaml"], capsys)
    assert code == 1 and "--target" in err and "--poses" in err
