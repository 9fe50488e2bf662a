"""`vdga ground` command: the ground plane of every depth frame of a recording -> ground.csv.

The per-frame work is :class:`vdga.ground.NormalRansacGround` (what ``vdga process`` runs);
this module only streams a recording through it, adds the world frame from the IMU and the
mount, and writes ``ground.csv`` (DESIGN.md columns). :func:`ground_table` is reused by
``tools/eval_ground.py``.
"""

from __future__ import annotations

import json
import math
import sys
import time
from pathlib import Path

import typer

_BATCH = 64


def ground_table(
    rec, mount=None, config=None, *, random_state: int = 0, progress=None, tilt_correction: bool = True
) -> dict:
    """Run the ground estimator over a recording's depth frames.

    Parameters
    ----------
    rec : vdga.io.Recording
        An open recording with a depth stream.
    mount : vdga.geometry.MountCalibration, optional
        ``T_cam_imu`` and time offset; with the recording's IMU orientation it gives the world
        frame (``R_WC = R_WS(t_cam + timeshift) R_SC``) and the gravity prior. Without it (or
        without an IMU) the world columns are NaN and no prior is used.
    config : vdga.ground.GroundConfig, optional
        Estimator settings.
    random_state : int
        Seed of the estimator.
    progress : callable(done, total), optional
        Called every batch.
    tilt_correction : bool
        Remove the IMU fusion's slowly varying tilt bias from the orientation first
        (:class:`vdga.geometry.TiltBiasCorrector`, fitted on the whole IMU series; needs >= 4 s),
        then smooth it with :class:`vdga.geometry.GyroOrientationSmoother` (20 s window).

    Returns
    -------
    dict of ndarray
        ``stamp_ns`` (F,) int64, ``status`` (F,) str, ``normal_c`` (F, 3), ``normal_w`` (F, 3),
        ``height_m`` (F,), ``incl_x_deg``, ``incl_y_deg`` (F,), ``inliers`` (F,) int,
        ``inlier_ratio``, ``quality``, ``ms`` (F,), ``R_world_cam`` (F, 3, 3) (NaN where the
        IMU does not cover a frame), ``t0_ns`` (int: first stamp of depth or IMU).
    """
    import numpy as np

    from vdga._errors import RecordingError
    from vdga.conventions import FrameStatus
    from vdga.geometry import camera_orientation
    from vdga.ground import NormalRansacGround, inclinations_deg
    from vdga.records import DepthFrame, StreamKind

    camera = rec.camera or (mount.camera if mount is not None else None)
    if camera is None:
        raise RecordingError(
            rec.path, "no camera info in the recording and no intrinsics in the mount file"
        )
    imu = None
    if mount is not None and rec.has(StreamKind.IMU):
        imu = rec.read_imu()
        fin = imu.finite
        imu_t, imu_q = imu.stamp_ns[fin], imu.quat_xyzw[fin]
        if imu_t.size < 2:
            imu = None
        elif tilt_correction and imu_t[-1] - imu_t[0] >= 4 * 1_000_000_000:
            from vdga.geometry import TiltBiasCorrector, smooth_if_consistent

            tilt = TiltBiasCorrector().fit(imu_t, imu_q, imu.accel_m_s2[fin])
            imu_q = tilt.correct(imu_t, imu_q)
            # The same offline chain as `vdga process` (pipeline.orientation_smoothing).
            q_s, _ = smooth_if_consistent(imu_t, imu_q, imu.gyro_rad_s[fin])
            if q_s is not None:
                good = np.all(np.isfinite(q_s), axis=1)
                imu_t, imu_q = imu_t[good], q_s[good]
    total = rec.topics.get(rec.topic_map.depth, ("", 0))[1]
    est = NormalRansacGround(config=config, random_state=random_state)
    cols: dict[str, list] = {k: [] for k in (
        "stamp_ns", "status", "normal_c", "normal_w", "height_m", "inliers", "inlier_ratio",
        "quality", "ms", "R_world_cam",
    )}  # fmt: skip
    perf = time.perf_counter
    stream = rec.stream({StreamKind.DEPTH})
    done = 0
    while True:
        batch = []
        for r in stream:
            if isinstance(r, DepthFrame):
                batch.append(r)
                if len(batch) == _BATCH:
                    break
        if not batch:
            break
        stamps = np.fromiter((r.stamp_ns for r in batch), np.int64, len(batch))
        R_all = np.full((len(batch), 3, 3), np.nan)
        if imu is not None:
            R_wc, valid = camera_orientation(imu_t, imu_q, stamps, mount)
            R_all[valid] = R_wc.as_matrix()[valid]
        for k, r in enumerate(batch):
            R = R_all[k]
            has_R = bool(np.isfinite(R[0, 0]))
            a = perf()
            # Gravity (down) in C = R_CW (0, 0, -1) = -(third row of R_WC).
            est.estimate(r.depth_m, camera, gravity_c=-R[2] if has_R else None)
            p = est.plane_
            n_w = R @ p.normal_c if (has_R and p.ok) else np.full(3, np.nan)
            ms = (perf() - a) * 1e3
            cols["stamp_ns"].append(r.stamp_ns)
            cols["status"].append(p.status)
            cols["normal_c"].append(p.normal_c)
            cols["normal_w"].append(n_w)
            cols["height_m"].append(p.height_m if p.ok else math.nan)
            cols["inliers"].append(p.inliers)
            cols["inlier_ratio"].append(p.inlier_ratio)
            cols["quality"].append(p.quality)
            cols["ms"].append(ms)
            cols["R_world_cam"].append(R)
        done += len(batch)
        if progress is not None:
            progress(done, total)
    out = {k: np.asarray(v) for k, v in cols.items()}
    out["stamp_ns"] = out["stamp_ns"].astype(np.int64).reshape(-1)
    out["normal_c"] = out["normal_c"].reshape(-1, 3)
    out["normal_w"] = out["normal_w"].reshape(-1, 3)
    out["R_world_cam"] = out["R_world_cam"].reshape(-1, 3, 3)
    out["status"] = out["status"].astype(str).reshape(-1)
    out["incl_x_deg"], out["incl_y_deg"] = inclinations_deg(out["normal_w"])
    firsts = [int(out["stamp_ns"].min())] if out["stamp_ns"].size else []
    if imu is not None:
        firsts.append(int(imu_t.min()))
    out["t0_ns"] = min(firsts) if firsts else 0
    out["n_ok"] = int(np.sum(out["status"] == FrameStatus.OK))
    return out


def write_ground_csv(path: Path, table: dict) -> None:
    """Write ``ground.csv`` (columns :data:`vdga.conventions.GROUND_COLUMNS`)."""
    import csv

    import numpy as np

    from vdga.conventions import GROUND_COLUMNS, ns_to_s

    def num(v, fmt):
        return "" if not np.isfinite(v) else format(v, fmt)

    t = ns_to_s(table["stamp_ns"], table["t0_ns"])
    with open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(GROUND_COLUMNS)
        for i in range(table["stamp_ns"].size):
            n = table["normal_w"][i]
            w.writerow([
                f"{t[i]:.6f}", int(table["stamp_ns"][i]), table["status"][i],
                num(n[0], ".6f"), num(n[1], ".6f"), num(n[2], ".6f"),
                num(table["height_m"][i], ".5f"),
                num(table["incl_x_deg"][i], ".4f"), num(table["incl_y_deg"][i], ".4f"),
                int(table["inliers"][i]), f"{table['inlier_ratio'][i]:.4f}",
                f"{table['ms'][i]:.3f}",
            ])  # fmt: skip


def summarize(table: dict) -> dict:
    """Counts per status, compute-time median/95th percentile, inclination mean +- std."""
    import numpy as np

    from vdga.conventions import FrameStatus

    st = table["status"]
    ok = st == FrameStatus.OK
    ms = table["ms"]
    res = {
        "frames": int(st.size),
        **{s: int(np.sum(st == s)) for s in FrameStatus.ALL},
        "ms_median": float(np.median(ms)) if ms.size else None,
        "ms_p95": float(np.percentile(ms, 95)) if ms.size else None,
    }
    for k in ("incl_x_deg", "incl_y_deg", "height_m"):
        v = table[k][ok]
        v = v[np.isfinite(v)]
        res[k] = {"mean": float(v.mean()), "std": float(v.std())} if v.size else None
    return res


def register(app: typer.Typer) -> None:
    """Add this module's commands to the given Typer app."""

    @app.command("ground")
    def ground(
        rec: Path = typer.Argument(  # noqa: B008
            ..., help="Recording: ROS1 .bag, ROS2 bag folder or .mcap file."
        ),
        mount: Path | None = typer.Option(  # noqa: B008
            None,
            "--mount",
            "-m",
            metavar="YAML",
            help="Kalibr camchain-imucam.yaml (default: <stem>.mount.yaml beside REC if present). "
            "Without it the world columns are empty.",
        ),
        out: Path = typer.Option(Path("ground.csv"), "--out", "-o", help="Output CSV."),  # noqa: B008
        json_out: bool = typer.Option(False, "--json", help="Print a JSON summary on stdout."),
        dissertation: bool = typer.Option(
            False,
            "--dissertation",
            help="Use the dissertation's numbers (GroundConfig.dissertation()).",
        ),
        crop_m: float | None = typer.Option(
            None, "--crop-m", help="Crop distance (z-depth), metres."
        ),
        topic: list[str] = typer.Option(  # noqa: B008
            [], "--topic", metavar="KIND=/NAME", help="Remap a stream, e.g. depth=/camera/depth."
        ),
        seed: int = typer.Option(0, "--seed", help="RANSAC seed."),
        tilt_correction: bool = typer.Option(
            True,
            "--tilt-correction/--no-tilt-correction",
            help="Remove the IMU's slowly varying tilt bias from the orientation (world columns).",
        ),
    ) -> None:
        """Ground plane of every depth frame (camera and world frame) -> ground.csv.

        Crop 1 m, 30 mm voxels, voxel normals, normal-constrained RANSAC and a least-squares
        refit; status ok / no_plane / invalid_frame per frame. With a mount file the IMU
        orientation gives the world normal, the inclinations and a gravity prior.

        Example: vdga ground walk.bag --mount walk.mount.yaml -o ground.csv --json
        """
        import dataclasses

        from vdga.ground import GroundConfig
        from vdga.io import find_sidecar_mount, open_recording, parse_topic_overrides, read_mount

        if mount is None:
            mount = find_sidecar_mount(rec)
        m = read_mount(mount) if mount is not None else None
        cfg = GroundConfig.dissertation() if dissertation else GroundConfig()
        if crop_m is not None:
            cfg = dataclasses.replace(cfg, crop_m=crop_m)
        show = sys.stderr.isatty() and not json_out

        def progress(done: int, total: int) -> None:
            if show:
                sys.stderr.write(f"\rground {rec.name}: {done}/{total} frames")
                sys.stderr.flush()

        tm = parse_topic_overrides(topic)
        with open_recording(rec, tm) as r:
            table = ground_table(
                r, m, cfg, random_state=seed, progress=progress, tilt_correction=tilt_correction
            )
        if show:
            sys.stderr.write("\r\033[K")
        write_ground_csv(out, table)
        summary = {"recording": str(rec), "out": str(out), "mount": str(mount) if mount else None,
                   **summarize(table)}  # fmt: skip
        if json_out:
            typer.echo(json.dumps(summary, indent=2))
        else:
            ix, iy = summary["incl_x_deg"], summary["incl_y_deg"]
            typer.echo(
                f"{summary['frames']} frames: {summary['ok']} ok, {summary['no_plane']} no_plane, "
                f"{summary['invalid_frame']} invalid_frame; median {summary['ms_median'] or 0:.2f} ms/frame"
            )
            if ix is not None:
                typer.echo(
                    f"inclination x {ix['mean']:.2f} +- {ix['std']:.2f} deg, "
                    f"y {iy['mean']:.2f} +- {iy['std']:.2f} deg -> {out}"
                )
            else:
                typer.echo(f"(no world frame: no mount/IMU) -> {out}")
