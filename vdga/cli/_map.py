"""`vdga map` command: KISS-ICP odometry over a recording's depth frames -> ground map (.ply).

:func:`map_recording` streams a recording through :class:`vdga.odometry.KissIcpOdometry`
with the IMU orientation (through the mount) as each frame's rotation guess; it is reused by
``tools/eval_odometry.py``.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import typer


def map_recording(rec, mount=None, config=None, *, random_state: int = 0, progress=None):
    """Run the odometry over a recording.

    Parameters
    ----------
    rec : vdga.io.Recording
        An open recording with a depth stream.
    mount : vdga.geometry.MountCalibration, optional
        With the recording's IMU it gives ``R_WC = R_WS(t_cam + timeshift) R_SC`` per frame
        (the rotation guess). Without it (or without an IMU) ICP runs alone.
    config : vdga.odometry.OdometryConfig, optional
        Odometry settings.
    random_state : int
        Seed of the ground estimator.
    progress : callable(done, total), optional
        Called every 32 frames.

    Returns
    -------
    odo : vdga.odometry.KissIcpOdometry
        The fitted estimator (``stamp_ns_``, ``T_world_cam_``, ``ground_map_`` ...).
    info : dict
        ``frames``, ``imu_aided`` (frames with an IMU prior), ``frames_stamp_not_increasing``
        (frames skipped: stamp not after the previous one), ``seconds`` (wall time).
    """
    import numpy as np

    from vdga._errors import RecordingError
    from vdga.geometry import camera_orientation
    from vdga.odometry import KissIcpOdometry
    from vdga.records import DepthFrame, StreamKind

    camera = rec.intrinsics(mount)
    if camera is None:
        raise RecordingError(
            rec.path, "no camera info in the recording and no intrinsics in the mount file"
        )
    if not rec.has(StreamKind.DEPTH):
        raise RecordingError(rec.path, "no depth stream", topic=rec.topic_map.depth)
    imu_t = imu_q = None
    if mount is not None and rec.has(StreamKind.IMU):
        imu = rec.read_imu()
        fin = imu.finite
        if np.count_nonzero(fin) >= 2:
            imu_t, imu_q = imu.stamp_ns[fin], imu.quat_xyzw[fin]
    total = rec.topics.get(rec.topic_map.depth, ("", 0))[1]
    odo = KissIcpOdometry(config=config, random_state=random_state).reset()
    aided = done = back = 0
    last_ns = None
    t0 = time.perf_counter()
    for r in rec.stream({StreamKind.DEPTH}):
        if not isinstance(r, DepthFrame):
            continue
        if last_ns is not None and r.stamp_ns <= last_ns:
            # Odometry integrates forward in time: a frame whose stamp goes back (or repeats)
            # is skipped and counted, as `vdga info` and `vdga process` count it.
            back += 1
            continue
        last_ns = r.stamp_ns
        R = None
        if imu_t is not None:
            R_wc, valid = camera_orientation(imu_t, imu_q, np.int64(r.stamp_ns), mount)
            if valid:
                R = R_wc.as_matrix()
                aided += 1
        odo.update(r.stamp_ns, r.depth_m, camera, R)
        done += 1
        if progress is not None and done % 32 == 0:
            progress(done, total)
    odo.finish()
    if done == 0:
        raise RecordingError(rec.path, "no depth frames", topic=rec.topic_map.depth)
    return odo, {"frames": done, "imu_aided": aided, "frames_stamp_not_increasing": back,
                 "seconds": time.perf_counter() - t0}  # fmt: skip


def write_trajectory_csv(path: Path, stamp_ns, T_world_cam) -> None:
    """Write ``stamp_ns, x, y, z, qx, qy, qz, qw`` per frame (W, metres; R_WC quaternion)."""
    import csv

    import numpy as np
    from scipy.spatial.transform import Rotation

    T = np.asarray(T_world_cam)
    q = Rotation.from_matrix(T[:, :3, :3]).as_quat()
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(["stamp_ns", "x", "y", "z", "qx", "qy", "qz", "qw"])
        for k in range(len(T)):
            w.writerow([int(stamp_ns[k]), *(f"{v:.6f}" for v in T[k, :3, 3]),
                        *(f"{v:.8f}" for v in q[k])])  # fmt: skip


def read_trajectory_csv(path: Path):
    """Read a trajectory CSV written by :func:`write_trajectory_csv` -> (stamp_ns, T (N,4,4))."""
    import numpy as np
    from scipy.spatial.transform import Rotation

    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2, dtype=np.float64)
    stamps = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=1, usecols=0, dtype=np.int64)
    T = np.tile(np.eye(4), (len(data), 1, 1))
    T[:, :3, :3] = Rotation.from_quat(data[:, 4:8]).as_matrix()
    T[:, :3, 3] = data[:, 1:4]
    return stamps, T


def write_ply(path: Path, points) -> None:
    """Write points (M, 3) in metres as a PLY point cloud (Open3D)."""
    import numpy as np
    import open3d as o3d

    from vdga._errors import InputError

    pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, np.float64)))
    if not o3d.io.write_point_cloud(str(path), pcd):
        raise InputError(f"could not write the point cloud ({len(pcd.points)} points) to {path}")


def register(app: typer.Typer) -> None:
    """Add this module's commands to the given Typer app."""

    @app.command("map")
    def map_cmd(
        rec: Path = typer.Argument(  # noqa: B008
            ..., help="Recording: ROS1 .bag, ROS2 bag folder or .mcap file."
        ),
        mount: Path | None = typer.Option(  # noqa: B008
            None,
            "--mount",
            "-m",
            metavar="YAML",
            help="Kalibr camchain-imucam.yaml (default: <stem>.mount.yaml beside REC if present). "
            "Without it ICP runs without the IMU rotation guess.",
        ),
        out: Path = typer.Option(Path("map.ply"), "--out", "-o", help="Ground map (.ply)."),  # noqa: B008
        trajectory: Path | None = typer.Option(  # noqa: B008
            None,
            "--trajectory",
            "-t",
            help="Also write the camera trajectory CSV "
            "(stamp_ns, x, y, z, qx, qy, qz, qw; T_world_cam).",
        ),
        json_out: bool = typer.Option(False, "--json", help="Print a JSON summary on stdout."),
        topic: list[str] = typer.Option(  # noqa: B008
            [], "--topic", metavar="KIND=/NAME", help="Remap a stream, e.g. depth=/camera/depth."
        ),
        seed: int = typer.Option(0, "--seed", help="Seed of the ground estimator."),
    ) -> None:
        """KISS-ICP depth odometry (IMU rotation as the guess) and a ground map -> map.ply.

        Each depth frame is back-projected, downsampled and registered to KISS-ICP's local
        map; the ground inliers of every frame are accumulated in the world frame (ENU, origin
        at the first camera position). On a flat, featureless floor depth cannot see sliding:
        read docs/odometry.md for what the trajectory is good for.

        Example: vdga map walk.bag --mount walk.mount.yaml -o map.ply --trajectory traj.csv
        """
        import numpy as np

        from vdga._errors import InputError
        from vdga.io import find_sidecar_mount, open_recording, parse_topic_overrides, read_mount

        if out.suffix.lower() != ".ply":
            raise InputError(f"--out must end in .ply, got {out}")
        from vdga.cli._paths import atomic_output, check_output

        if mount is None:
            mount = find_sidecar_mount(rec)
        check_output(out, rec, mount, what="ground map PLY")
        if trajectory is not None:
            check_output(trajectory, rec, mount, option="--trajectory", what="trajectory CSV")
            if trajectory.resolve() == out.resolve():
                raise InputError(f"--trajectory {trajectory} is also --out: give two files")
        m = read_mount(mount) if mount is not None else None
        show = sys.stderr.isatty() and not json_out

        def progress(done: int, total: int) -> None:
            if show:
                sys.stderr.write(f"\rmap {rec.name}: {done}/{total} frames")
                sys.stderr.flush()

        tm = parse_topic_overrides(topic)
        with open_recording(rec, tm) as r:
            odo, info = map_recording(r, m, random_state=seed, progress=progress)
        if show:
            sys.stderr.write("\r\033[K")
        if len(odo.ground_map_) == 0:
            # Open3D refuses an empty cloud; its failure named the hidden temporary file.
            raise InputError(
                f"{rec}: no ground points in any of {info['frames']} depth frames of "
                f"{r.topic_map.depth} (no frame had a ground plane): {out} not written; "
                f"see `vdga ground {rec.name}` for why"
            )
        with atomic_output(out) as tmp:
            write_ply(tmp, odo.ground_map_)
        if trajectory is not None:
            with atomic_output(trajectory) as tmp:
                write_trajectory_csv(tmp, odo.stamp_ns_, odo.T_world_cam_)
        p = odo.T_world_cam_[:, :3, 3]
        summary = {
            "recording": str(rec), "out": str(out),
            "trajectory": str(trajectory) if trajectory else None,
            "mount": str(mount) if mount else None, **info,
            "ms_per_frame": 1e3 * info["seconds"] / info["frames"],
            "ground_frames": int(odo.ground_ok_.sum()), "map_points": len(odo.ground_map_),
            "path_m": float(np.sum(np.linalg.norm(np.diff(p, axis=0), axis=1))),
            "final_position_m": [float(v) for v in p[-1]],
        }  # fmt: skip
        if json_out:
            typer.echo(json.dumps(summary, indent=2))
        else:
            typer.echo(
                f"{summary['frames']} frames ({summary['imu_aided']} IMU-aided), "
                f"{summary['ms_per_frame']:.1f} ms/frame; ground map {summary['map_points']} "
                f"points from {summary['ground_frames']} frames -> {out}"
            )
            if info["frames_stamp_not_increasing"]:
                typer.echo(
                    f"  skipped {info['frames_stamp_not_increasing']} depth frames of "
                    f"{r.topic_map.depth} whose stamp is not after the previous frame's"
                )
