"""Each loader on the real files, checked against the source's own README (rates, units,
counts, known sample values); bad files raise one DatasetError naming the file.

Skips with the reason when ../shared/data (beside the repository) is absent.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from vdga import VdgaError
from vdga.datasets import (
    IPOL_TRIALS,
    REKLAB_RECORDS,
    DatasetError,
    load_alzuhiri_camimu,
    load_bouguet_left,
    load_gatk_gait,
    load_ipol_gait,
    load_reklab_ankle,
    load_slambook2_rgbd,
    load_tum_depth,
    read_tum_trajectory,
    source_dir,
    write_tum_trajectory,
)

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


def _need(name: str) -> Path:
    if not (DATA / name).is_dir():
        pytest.skip(f"shared data {name} absent at {DATA.resolve()}")
    return DATA


def test_slambook2_frames_intrinsics_and_poses():
    s = load_slambook2_rgbd(_need("slambook2_rgbd"))
    assert s.names == ("1", "2", "3", "4", "5")
    assert s.depth_raw.shape == (5, 480, 640) and s.depth_raw.dtype == np.uint16
    assert s.color_bgr.shape == (5, 480, 640, 3)
    cam = s.camera
    assert (cam.fx, cam.fy, cam.cx, cam.cy) == (518.0, 519.0, 325.5, 253.5)  # joinMap.cpp
    d = s.depth_m
    valid = np.isfinite(d).mean(axis=(1, 2))
    assert np.all((valid > 0.67) & (valid < 0.74))  # README: 68-73 % valid
    assert 0.70 < np.nanmin(d) and np.nanmax(d) < 9.83  # README: 0.71-9.82 m
    med = np.nanmedian(d, axis=(1, 2))
    assert np.all((med > 2.65) & (med < 3.25))  # README: median 2.7-3.2 m
    # pose.txt is T_W_C; the world is close to the first camera's frame.
    assert s.T_world_cam.shape == (5, 4, 4)
    np.testing.assert_allclose(s.T_world_cam[:, 3], [[0, 0, 0, 1]] * 5)
    R = s.T_world_cam[:, :3, :3]
    np.testing.assert_allclose(R @ R.transpose(0, 2, 1), np.tile(np.eye(3), (5, 1, 1)), atol=1e-6)
    # README table: n_W = R_WC n_C for frame 1's floor, (-0.062, -0.961, -0.270) -> (-0.062, -0.957, -0.284).
    n_w = R[0] @ np.array([-0.062, -0.961, -0.270])
    np.testing.assert_allclose(n_w, [-0.062, -0.957, -0.284], atol=0.02)


def test_tum_depth_scale_and_statistics():
    t = load_tum_depth(_need("tum_depth"))
    assert len(t) == 1 and t.depth_units_per_m == 5000.0 and t.T_world_cam is None
    assert (t.camera.fx, t.camera.cx, t.camera.cy) == (525.0, 319.5, 239.5)
    d = t.depth_m[0]
    assert d.dtype == np.float32 and d.shape == (480, 640)
    assert np.isfinite(d).mean() == pytest.approx(0.808, abs=0.001)  # README: 80.8 % valid
    assert np.nanmin(d) == pytest.approx(1.46, abs=0.01)  # README: 1.46-9.33 m, median 2.42
    assert np.nanmax(d) == pytest.approx(9.33, abs=0.01)
    assert np.nanmedian(d) == pytest.approx(2.42, abs=0.01)


def test_bouguet_images_target_and_reference():
    b = load_bouguet_left(_need("bouguet_left"))
    assert b.images.shape == (13, 480, 640) and b.images.dtype == np.uint8
    assert b.bouguet_index[-1] == 14 and 10 not in b.bouguet_index  # left15 = his image 14
    assert (b.target.cols, b.target.rows, b.target.col_spacing_m) == (9, 6, 0.03)
    cam = b.reference_camera
    assert (cam.fx, cam.cx, cam.cy, cam.dist[0]) == (533.5, 341.6, 235.2, -0.288)
    assert sorted(b.T_cam_board_mm) == list(range(1, 15))
    # Board planes 240-450 mm from the camera (README); image 14's at 330.1 mm (OpenCV: 332.2).
    dist = {k: abs(T[:3, 2] @ T[:3, 3]) for k, T in b.T_cam_board_mm.items()}
    assert 235 < min(dist.values()) and max(dist.values()) < 455
    assert dist[14] == pytest.approx(330.1, abs=0.1)


@pytest.mark.parametrize(
    "name, mean_q, std_q, mean_tq, std_tq",
    [  # README table: position mean / std (rad), torque mean / std (N m)
        ("z_pf", 0.1506, 0.0158, -6.56, 2.38),
        ("z_pf2", 0.0740, 0.0150, -12.73, 3.41),
        ("z_df", 0.1524, 0.0159, -3.45, 2.01),
        ("z_df2", 0.1540, 0.0161, -1.80, 1.33),
        ("z_df3", 0.0774, 0.0154, -2.79, 2.73),
    ],
)
def test_reklab_records(name, mean_q, std_q, mean_tq, std_tq):
    r = load_reklab_ankle(name, _need("reklab_ankle"))
    assert r.rate_hz == pytest.approx(1000.0) and r.time_s.size == 60_000
    assert r.time_s[0] == 0.0 and r.time_s[-1] == pytest.approx(59.999)
    assert r.position_rad.mean() == pytest.approx(mean_q, abs=1e-4)
    assert r.position_rad.std() == pytest.approx(std_q, abs=1e-4)
    assert r.torque_nm.mean() == pytest.approx(mean_tq, abs=0.01)
    assert r.torque_nm.std() == pytest.approx(std_tq, abs=0.01)


def test_gatk_tables_and_reference_ranges():
    g = load_gatk_gait(_need("gatk_gait"))
    assert (
        g.time_s.size == 301
        and g.time_s[0] == pytest.approx(7.0)
        and g.time_s[-1] == pytest.approx(10.0)
    )
    assert np.median(np.diff(g.time_s)) == pytest.approx(0.01)
    assert sum(int(np.isnan(v).sum()) for v in g.raw.values()) == 22  # README: 22 NaN markers
    ankle = np.degrees(g.ankle_angle_rad)
    assert ankle.min() == pytest.approx(-101.7, abs=0.05) and ankle.max() == pytest.approx(
        -62.4, abs=0.05
    )
    assert g.ankle_moment_nm_per_kg.max() == pytest.approx(1.793, abs=0.001)
    assert g.ankle_moment_nm_per_kg.min() == pytest.approx(-0.066, abs=0.001)
    # The right foot on the plate 7.21-7.99 s, 8.41-9.18 s and from 9.60 s (README).
    on = g.time_s[g.stance]
    assert on[0] == pytest.approx(7.21, abs=0.015) and on[-1] == pytest.approx(10.0)
    assert g.grf_time_s.size == 5559
    assert g.grf_time_s[0] == pytest.approx(534.1335) and g.grf_time_s[-1] == pytest.approx(
        589.7124
    )
    assert np.median(np.diff(g.grf_time_s)) * 1e3 == pytest.approx(9.997, abs=0.01)
    assert g.grf_vertical_n.min() == pytest.approx(-22.9, abs=0.05)
    assert g.grf_vertical_n.max() == pytest.approx(1039.5, abs=0.05)


# README table: rows of rf, right steps, median right stride (s), lost packets in the trial (rf)
_IPOL = {"1-1": (2913, 18, 1.11, 0), "2-1": (2925, 17, 1.39, 0), "7-1": (3520, 20, 1.14, 125),
         "13-2": (3196, 18, 1.19, 0)}  # fmt: skip


@pytest.mark.parametrize("code", list(_IPOL))
def test_ipol_trials(code):
    rows, steps, stride, lost = _IPOL[code]
    t = load_ipol_gait(code, "right", _need("ipol_gait"))
    assert t.stamp_ns.size == rows and t.rate_hz == 100.0
    assert t.heel_strike_ns.size == steps and t.toe_off_ns.size == steps
    # Packets lost over the rows of TrialBoundaries (the README counts by row index).
    s, e = t.meta["TrialBoundaries"]
    assert int(np.diff(t.stamp_ns[s : e + 1] // 10_000_000).sum()) - (e - s) == lost
    # Median stride over the straight walking (strides spanning the U-turn left out).
    hs = t.heel_strike_ns
    s = np.diff(hs) / 1e9
    straight = (hs[1:] < t.uturn_ns[0]) | (hs[:-1] > t.uturn_ns[1])
    assert np.median(s[straight]) == pytest.approx(stride, abs=0.03)
    # Swing [toe-off, heel-strike] lasts ~0.37-0.51 s (median per trial).
    assert 0.35 < np.median((t.heel_strike_ns - t.toe_off_ns) / 1e9) < 0.53
    # At rest at the start: |a| ~ 9.87-10.3 m/s^2, gyro ~0.01 rad/s (README).
    rest = slice(0, 50)
    assert 9.7 < np.median(np.linalg.norm(t.accel_m_s2[rest], axis=1)) < 10.4
    assert np.median(np.linalg.norm(t.gyro_rad_s[rest], axis=1)) < 0.05
    assert 8 < np.linalg.norm(t.gyro_rad_s, axis=1).max() < 25  # peaks ~12-20: rad/s, not deg/s


def test_ipol_every_trial_loads_with_left_foot_steps():
    root = _need("ipol_gait")
    # README: steps L for the first trials 17, 16, 16.
    assert [load_ipol_gait(c, "left", root).heel_strike_ns.size for c in IPOL_TRIALS[:3]] == [
        17,
        16,
        16,
    ]
    trials = [load_ipol_gait(c, "right", root) for c in IPOL_TRIALS]
    assert sum(t.heel_strike_ns.size for t in trials) == 355  # README's R column summed
    dup = {t.code: t.n_duplicates for t in trials if t.n_duplicates}
    assert set(dup) <= {"11-1"} and all(np.all(np.diff(t.stamp_ns) > 0) for t in trials)


def test_alzuhiri_log_and_poses():
    a = load_alzuhiri_camimu(_need("alzuhiri_camimu"))
    assert a.imu_stamp_ns.size == 737
    assert (a.imu_stamp_ns[-1] - a.imu_stamp_ns[0]) / 1e9 == pytest.approx(49.06, abs=0.01)
    assert np.median(np.diff(a.imu_stamp_ns)) / 1e6 == pytest.approx(66.9, abs=0.1)
    # First row 21:14:49.639458988.
    assert a.imu_stamp_ns[0] == ((21 * 60 + 14) * 60 + 49) * 10**9 + 639458988
    np.testing.assert_allclose(np.degrees(a.gyro_rad_s[0]), [0.12, -0.56, -3.19], atol=1e-9)
    assert np.median(np.linalg.norm(a.linear_accel_m_s2, axis=1)) == pytest.approx(0.22, abs=0.02)
    np.testing.assert_allclose(a.quat_xyzw[0], [-0.60, -0.24, 0.76, -0.02])
    assert np.flatnonzero(~a.quat_ok).tolist() == [77, 85, 269, 660, 709]
    assert len(a.R_cam_board) == 648 and a.cam_rate_hz == 15.0
    z = a.t_cam_board_m[:, 2]
    assert 0.33 < z.min() and z.max() < 0.41  # tvecs in cm: z 34-40 cm
    assert np.median(np.linalg.norm(a.t_cam_board_m, axis=1)) == pytest.approx(0.409, abs=0.001)
    step = np.degrees((a.R_cam_board[1:] * a.R_cam_board[:-1].inv()).magnitude())
    assert np.median(step) == pytest.approx(0.71, abs=0.01) and step.max() == pytest.approx(
        2.93, abs=0.01
    )
    assert a.K_fisheye[0, 0] == pytest.approx(588.673089) and a.D_fisheye[0] == pytest.approx(
        0.046992, abs=1e-6
    )
    assert a.K_undistorted[0, 2] == pytest.approx(831.5)
    # T_board_cam inverts the board pose.
    T = a.T_board_cam[10]
    np.testing.assert_allclose(
        a.R_cam_board[10].apply(T[:3, 3]) + a.t_cam_board_m[10], 0, atol=1e-12
    )


# ---------------------------------------------------------------- bad files name the file
def test_missing_source_names_the_folder(tmp_path):
    with pytest.raises(DatasetError, match=r"tum_depth: source tum_depth not found"):
        load_tum_depth(tmp_path)
    with pytest.raises(DatasetError, match="unknown source"):
        source_dir("kitti", tmp_path)


def _copy(name: str, tmp_path: Path) -> Path:
    src = _need(name) / name
    dst = tmp_path / name
    shutil.copytree(src, dst)
    return dst


def test_corrupt_files_raise_one_line_naming_them(tmp_path):
    s = _copy("slambook2_rgbd", tmp_path)
    (s / "pose.txt").write_text("0 0 0 0 0 0 1\n" * 4)
    with pytest.raises(DatasetError, match=r"pose\.txt: pose\.txt: expected shape 5x7"):
        load_slambook2_rgbd(tmp_path)
    (s / "pose.txt").write_text("0 0 0 0 0 0 2\n" * 5)
    with pytest.raises(DatasetError, match=r"pose\.txt: line 1: quaternion norm 2"):
        load_slambook2_rgbd(tmp_path)
    r = _copy("reklab_ankle", tmp_path)
    np.savez(r / "z_pf.npz", t=np.arange(3.0), position_rad=np.zeros(3))
    with pytest.raises(DatasetError, match=r"z_pf\.npz: expected arrays"):
        load_reklab_ankle("z_pf", tmp_path)
    obj = np.array([{"a": 1}], dtype=object)
    np.savez(r / "z_df.npz", t=obj, position_rad=obj, torque_nm=obj)  # would need pickle
    with pytest.raises(DatasetError, match=r"z_df\.npz"):
        load_reklab_ankle("z_df", tmp_path)
    i = _copy("ipol_gait", tmp_path)
    p = i / "GaitData" / "1-1_rf.txt"
    p.write_text("Acquisition frequency: 50 Hz\n" + p.read_text().split("\n", 1)[1])
    with pytest.raises(
        DatasetError, match=r"1-1_rf\.txt: line 1: expected 'Acquisition frequency: 100 Hz'"
    ):
        load_ipol_gait("1-1", root=tmp_path)
    a = _copy("alzuhiri_camimu", tmp_path)
    c = a / "imucam_log_final_cal.csv"
    lines = c.read_text().splitlines()
    c.write_text("\n".join([*lines[:3], "21:14:49, x, 1", *lines[4:]]))
    with pytest.raises(DatasetError, match=r"imucam_log_final_cal\.csv: line 4"):
        load_alzuhiri_camimu(tmp_path)
    assert issubclass(DatasetError, VdgaError)


def test_tum_trajectory_roundtrip_and_bad_lines(tmp_path):
    from scipy.spatial.transform import Rotation

    T = np.tile(np.eye(4), (3, 1, 1))
    T[:, :3, :3] = Rotation.from_rotvec([[0, 0, 0.1], [0.2, 0, 0], [0, 0.3, 0.1]]).as_matrix()
    T[:, :3, 3] = [[1, 2, 3], [4, 5, 6], [7, 8, 9.5]]
    stamp = np.array([1_000_000_001, 1_066_666_667, 2_000_000_000], np.int64)
    p = tmp_path / "traj.tum"
    write_tum_trajectory(p, stamp, T)
    s2, T2 = read_tum_trajectory(p)
    np.testing.assert_array_equal(s2, stamp)
    np.testing.assert_allclose(T2, T, atol=1e-8)
    p.write_text("1.0 0 0 0 0 0 0 1\n1.5 0 0 0 0 0 1\n")
    with pytest.raises(
        DatasetError, match=r"traj\.tum: line 2: expected 'timestamp tx ty tz qx qy qz qw'"
    ):
        read_tum_trajectory(p)
    p.write_text("2.0 0 0 0 0 0 0 1\n1.5 0 0 0 0 0 0 1\n")
    with pytest.raises(DatasetError, match="time stamps must increase"):
        read_tum_trajectory(p)


def test_loaders_are_public_and_reklab_names():
    import vdga.datasets as d

    assert set(REKLAB_RECORDS) == {"z_pf", "z_pf2", "z_df", "z_df2", "z_df3"}
    assert all(hasattr(d, n) for n in d.__all__)
