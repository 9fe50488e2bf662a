"""`vdga map` on the 5 s simulated level walk, scored against the simulator's truth.

What a shank-worn depth camera can and cannot give (numbers in docs/odometry.md): the
height and the tilt are observable from the floor, sliding along it is not.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from vdga.cli import main
from vdga.cli._map import read_trajectory_csv
from vdga.odometry import trajectory_errors


def _run(args, capsys):
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = exc.code
    cap = capsys.readouterr()
    return code, cap.out, cap.err


@pytest.fixture(scope="module")
def mapped(sim_walk_level, tmp_path_factory):
    bag, res = sim_walk_level
    out = tmp_path_factory.mktemp("odometry_map")
    ply, traj = out / "map.ply", out / "traj.csv"
    args = ["map", bag, "--mount", bag.with_name("level.mount.yaml"), "-o", ply, "-t", traj]
    try:
        main([str(a) for a in [*args, "--json"]])
    except SystemExit as exc:  # typer's standalone mode exits 0 on success
        assert exc.code in (0, None)
    return bag, res, ply, traj


@pytest.fixture(scope="module")
def scored(mapped):
    from vdga.io import open_recording

    bag, res, ply, traj = mapped
    stamps, T = read_trajectory_csv(traj)
    with open_recording(bag) as rec:
        truth = rec.read_truth()
        imu = rec.read_imu()
    tp = truth.camera_pose
    idx = np.searchsorted(tp.stamp_ns, stamps)
    assert np.array_equal(tp.stamp_ns[idx], stamps)  # one pose per depth frame, same stamps
    G = tp.values[idx]
    return stamps, T, G, imu, res, ply


def test_outputs(mapped, scored):
    import open3d as o3d

    stamps, T, G, *_ = scored
    _, _, ply, _ = mapped
    assert len(stamps) == len(G) > 200
    assert np.allclose(T[0, :3, 3], 0.0, atol=1e-6)  # origin at the first camera centre
    pcd = o3d.io.read_point_cloud(str(ply))
    assert len(pcd.points) > 1000


def test_height_and_tilt_follow_truth(scored):
    from vdga.geometry import camera_orientation

    stamps, T, G, imu, res, _ = scored
    e = trajectory_errors(T, G)
    # Measured: vertical RMS 12 mm, tilt median 1.3 deg, rotation median 2.0 deg.
    assert e["vertical_rms_m"] < 0.03
    assert e["rotation_median_deg"] < 3.5
    # The simulated IMU's orientation drifts (tilt median 3.2 deg here); the floor corrects it.
    R_imu, _ = camera_orientation(imu.stamp_ns, imu.quat_xyzw, stamps, res.mount)
    T_imu = G.copy()
    T_imu[:, :3, :3] = R_imu.as_matrix()
    imu_tilt = trajectory_errors(T_imu, G)["tilt_median_deg"]
    assert imu_tilt > 2.0
    assert e["tilt_median_deg"] < 0.7 * imu_tilt


def test_ground_map_lies_on_the_floor(mapped, scored):
    import open3d as o3d

    _, _, G, *_ = scored
    _, _, ply, _ = mapped
    pts = np.asarray(o3d.io.read_point_cloud(str(ply)).points) + G[0, :3, 3]
    # The level floor is z = 0 in the truth world; measured |z| median 25 mm, p95 65 mm
    # (the IMU orientation alone with no translation: 36 and 79 mm).
    z = np.abs(pts[:, 2])
    assert np.median(z) < 0.04
    assert np.percentile(z, 95) < 0.09


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (["map", "/nonexistent/walk.bag"], "walk.bag"),
        (["map", "{bag}", "-o", "{tmp}/map.txt"], ".ply"),
        (["map", "{bag}", "--mount", "{tmp}/missing.yaml", "-o", "{tmp}/m.ply"], "missing.yaml"),
    ],
)
def test_bad_input_is_one_line(sim_walk_level, tmp_path, capsys, args, match):
    bag, _ = sim_walk_level
    args = [a.format(bag=bag, tmp=tmp_path) for a in args]
    code, _, err = _run(args, capsys)
    assert code == 1
    assert err.startswith("vdga: error:") and err.count("\n") == 1
    assert match in err


def test_json_summary(sim_walk_level, tmp_path, capsys):
    """A short recording (first 40 frames written by the io writer) through the CLI."""
    from vdga.io import RecordingWriter, open_recording
    from vdga.records import DepthFrame, ImuSample, StreamKind

    bag, _ = sim_walk_level
    small = tmp_path / "small.bag"
    with open_recording(bag) as rec, RecordingWriter(small) as w:
        w.write_camera_info(0, rec.camera)
        n = 0
        for r in rec.stream({StreamKind.DEPTH, StreamKind.IMU}):
            if isinstance(r, DepthFrame):
                w.write_depth(r.stamp_ns, r.depth_m)
                n += 1
                if n == 40:
                    break
            elif isinstance(r, ImuSample):
                w.write_imu(r.stamp_ns, r.quat_xyzw, r.gyro_rad_s, r.accel_m_s2)
    mount = bag.with_name("level.mount.yaml")
    code, out, err = _run(
        ["map", small, "--mount", mount, "-o", tmp_path / "m.ply", "--json"], capsys
    )
    assert code == 0, err
    s = json.loads(out)
    assert s["frames"] == 40
    assert s["imu_aided"] >= 38
    assert s["map_points"] > 100
