"""`vdga gait fit` and `vdga gait eval`: phase models from recordings, and their errors.

Also holds :func:`load_walk` (a recording -> :class:`vdga.gait.GaitWalk`, running the ground
estimator over the depth frames when ground features are wanted), which ``tools/eval_gait.py``
reuses. Heavy imports stay inside the functions so ``vdga --help`` stays fast.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import typer

#: The dissertation's published numbers (7.4.2), for printing beside the thesis protocol.
DISSERTATION = {
    "imu": {"mean": 1.6, "std": 15.6, "within_10": 49.9},
    "imu+ground": {"mean": 0.2, "std": 7.6, "within_10": 90.8},
}


def _stderr_progress(label: str, enabled: bool):
    def progress(done: int, total: int) -> None:
        if enabled:
            sys.stderr.write(f"\r{label}: {done}/{total} depth frames")
            if done >= total:
                sys.stderr.write("\n")
            sys.stderr.flush()

    return progress


def ground_from_depth(rec, imu, mount, *, progress=None, random_state: int = 0):
    """The ground pass (:class:`vdga.ground.GroundPass`) over a recording's depth frames.

    The raw IMU orientation gives the gravity prior and the world normal (no tilt
    correction). A frame outside the IMU's range by more than
    :data:`vdga.pipeline.DEFAULT_MAX_EXTRAPOLATION_S` has a NaN world normal (its camera-frame
    plane stays); the features treat NaN as missing.

    Parameters
    ----------
    rec : vdga.io.Recording
        Open recording.
    imu : vdga.io.ImuSeries
        Its IMU samples (the orientation gives the gravity prior and the world normal).
    mount : MountCalibration

    Returns
    -------
    vdga.gait.GroundSeries
        On the IMU clock (camera stamp + timeshift).
    """
    import numpy as np

    from vdga.gait import GroundSeries
    from vdga.ground import GroundPass
    from vdga.records import StreamKind

    camera = rec.intrinsics(mount)
    if camera is None:
        from vdga._errors import RecordingError

        raise RecordingError(rec.path, "no camera info and no intrinsics in the mount file")
    fin = imu.finite
    total = rec.topics.get(rec.topic_map.depth, ("", 0))[1]
    gp = GroundPass(camera=camera, mount=mount, random_state=random_state)
    gp.run(
        rec.stream({StreamKind.DEPTH}), imu.stamp_ns[fin], imu.quat_xyzw[fin],
        progress=None if progress is None else (lambda done: progress(done, total)),
    )  # fmt: skip
    c = gp.columns_.arrays()
    t = c["stamp_ns"]
    keep = np.concatenate([[True], np.diff(t) > 0]) if t.size else np.zeros(0, bool)
    return GroundSeries.from_camera_stamps(
        t[keep],
        c["normal_c"][keep],
        c["height_m"][keep],
        timeshift_cam_imu_s=mount.timeshift_cam_imu_s,
        normal_w=c["normal_w"][keep],
    )


def ground_from_csv(path: Path, imu, mount):
    """A ``ground.csv`` of ``vdga process`` (world normals) as a GroundSeries in frame C."""
    import csv

    import numpy as np

    from vdga._errors import InputError
    from vdga.gait import GroundSeries
    from vdga.geometry import camera_orientations

    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    need = {"stamp_ns", "status", "nx", "ny", "nz", "height"}
    if not rows or not need <= set(rows[0]):
        raise InputError(f"{path}: not a ground.csv (need columns {sorted(need)})")

    def num(x: str) -> float:
        return float(x) if x not in ("", None) else np.nan

    t = np.array([int(r["stamp_ns"]) for r in rows], dtype=np.int64)
    ok = np.array([r["status"] == "ok" for r in rows])
    n_w = np.array([[num(r["nx"]), num(r["ny"]), num(r["nz"])] for r in rows])
    h = np.array([num(r["height"]) for r in rows])
    n_w[~ok] = np.nan
    h[~ok] = np.nan
    fin = imu.finite
    # n_C = R_CW n_W (DESIGN.md: n_W = R_WS(t_cam + shift) R_SC n_C), with the ground pass's
    # orientation (NaN beyond the IMU's ends: no camera-frame normal there either).
    R_wc = camera_orientations(imu.stamp_ns[fin], imu.quat_xyzw[fin], t, mount)
    n_c = np.einsum("kji,kj->ki", R_wc, n_w)
    n_c[~ok] = np.nan
    keep = np.concatenate([[True], np.diff(t) > 0])
    return GroundSeries.from_camera_stamps(
        t[keep],
        n_c[keep],
        h[keep],
        timeshift_cam_imu_s=mount.timeshift_cam_imu_s,
        normal_w=n_w[keep],
    )


def load_walk(
    rec_path: Path,
    *,
    mount_path: Path | None = None,
    ground: str = "none",
    ground_csv: Path | None = None,
    topics=None,
    progress=None,
):
    """A recording as a :class:`vdga.gait.GaitWalk` (IMU, FSR, truth, optional ground).

    Parameters
    ----------
    rec_path : Path
    mount_path : Path, optional
        Kalibr camchain-imucam.yaml; default ``<stem>.mount.yaml`` beside the recording.
    ground : {"none", "depth", "csv"}
        Where ground features come from: nowhere, the ground estimator on the depth frames,
        or ``ground_csv``.
    """
    import numpy as np

    from vdga._errors import InputError
    from vdga.datasets import read_heel_strike_events
    from vdga.gait import GaitWalk
    from vdga.io import find_sidecar_mount, open_recording, read_mount
    from vdga.records import StreamKind

    mount = None
    if ground != "none":
        mount_path = mount_path or find_sidecar_mount(rec_path)
        if mount_path is None:
            raise InputError(
                f"{rec_path}: ground features need the mount calibration: give --mount M.yaml"
            )
        mount = read_mount(mount_path)
    with open_recording(rec_path, **({} if topics is None else {"topics": topics})) as rec:
        imu = rec.read_imu()
        fin = imu.finite
        if fin.sum() < 2:
            from vdga._errors import RecordingError

            raise RecordingError(
                rec_path,
                f"{int(fin.sum())} of {fin.size} IMU samples are finite (gyro/accel NaN or "
                "inf): a phase model needs the IMU; check the IMU driver or --topic imu=...",
                topic=rec.topic_map.imu,
            )
        if not fin.all():
            from vdga._log import logger

            logger.warning("%s: dropping %d non-finite IMU samples", rec_path, int((~fin).sum()))
        # Without an FSR, a converted data set's reference strikes label the phase.
        events = None if rec.has(StreamKind.HEEL_PRESSURE) else read_heel_strike_events(rec)
        if events is None:
            t_fsr, v_fsr = rec.read_heel_pressure()
        else:
            t_fsr, v_fsr = np.zeros(0, np.int64), np.zeros(0)
        truth = rec.read_truth()
        g = None
        if ground == "depth":
            g = ground_from_depth(rec, imu, mount, progress=progress)
        elif ground == "csv":
            g = ground_from_csv(ground_csv, imu, mount)
    t = imu.stamp_ns[fin]
    order = np.concatenate([[True], np.diff(t) > 0])
    sel = np.flatnonzero(fin)[order]
    t = imu.stamp_ns[sel]
    truth_phase = None
    if truth.gait_phase is not None:
        tt, ph = truth.gait_phase
        tt = np.asarray(tt, dtype=np.int64)
        j = np.clip(np.searchsorted(tt, t), 0, tt.size - 1)
        truth_phase = np.where(tt[j] == t, np.asarray(ph, dtype=np.float64)[j], np.nan)
    fo = np.concatenate([[True], np.diff(t_fsr) > 0]) if t_fsr.size else np.zeros(0, bool)
    return GaitWalk(
        name=str(Path(rec_path).resolve()),
        stamp_ns=t,
        gyro_rad_s=imu.gyro_rad_s[sel],
        accel_m_s2=imu.accel_m_s2[sel],
        quat_xyzw=imu.quat_xyzw[sel],
        fsr_stamp_ns=t_fsr[fo],
        fsr_v=v_fsr[fo],
        ground=g,
        truth_phase=truth_phase,
        truth_heel_strike_ns=truth.heel_strike_ns,
        heel_strike_ns=events,
    )


#: Tokens of ``--features`` and their walk-frame (donning-invariant) counterparts used by
#: ``--estimator general``.
_GENERAL_TOKENS = {"imu": "inv+inv_norm", "orient": "inv_up", "ground": "inv_ground_n"}


def general_features(features: str) -> str:
    """The walk-frame feature string of ``--estimator general`` for ``--features``: ``imu``
    -> gyro/accel in the walk frame and the normalised rate; ``ground`` -> the world ground
    normal in the walk frame (the camera height is left out: with it the phase was worse on
    held-out people, docs/gait.md); the IMU's up direction
    in the walk frame when the recording has an orientation (``orient``, always added for
    recordings: vdga's IMU messages carry one); causal lags."""
    from vdga._errors import InputError

    toks = [t.strip() for t in features.lower().split("+") if t.strip()]
    if "imu" not in toks:
        raise InputError(f"--estimator general needs 'imu' in --features, got {features!r}")
    out: list[str] = []
    for t in [*toks, "orient"]:
        g = _GENERAL_TOKENS.get(t, t if t.startswith("inv") else None)
        if g is None:
            raise InputError(
                f"--estimator general: feature token {t!r} has no walk-frame form "
                "(use imu, orient, ground)"
            )
        out += [x for x in g.split("+") if x not in out]
    # One column order whatever the token order (the models of tools/eval_gait_population.py).
    order = ["inv", "inv_norm", "inv_up", "inv_ground_n", "inv_ground"]
    out.sort(key=lambda t: order.index(t) if t in order else len(order))
    return "+".join([*out, "lags"])


def estimator_for(kind: str, features: str):
    """(feature string, regressor, tracker) of ``--estimator general|thesis|causal``.

    ``general`` (default): boosted trees on the walk-frame features (invariant to how the
    unit was put on) with causal lags, followed by the phase-locked loop; what generalises to
    other people and donnings (docs/gait.md). ``thesis``: the dissertation's least squares on
    the phasor of exactly ``features``. ``causal``: a small MLP on ``features`` + the IMU
    orientation + causal lags/low-passes, followed by the phase-locked loop (all
    online-capable).
    """
    from vdga._errors import InputError
    from vdga.gait import GbmPhasorRegressor, MlpPhasorRegressor, PhasorRegressor, TrackerConfig

    if kind == "general":
        return general_features(features), GbmPhasorRegressor(), TrackerConfig()
    if kind == "thesis":
        return features, PhasorRegressor(), None
    if kind == "causal":
        toks = features.split("+")
        extra = [t for t in ("orient", "lags") if t not in toks]
        return "+".join(toks + extra), MlpPhasorRegressor(), TrackerConfig()
    raise InputError(f"--estimator must be 'general', 'thesis' or 'causal', got {kind!r}")


def regressor_of(model):
    """An unfitted regressor with the settings a saved model was fitted with."""
    from vdga.gait import GbmPhasorRegressor, MlpPhasorRegressor, PhasorRegressor

    params = dict(model.regressor.get("params", {}))
    if model.regressor["kind"] == "trees":
        return GbmPhasorRegressor(**params)
    if model.regressor["kind"] == "mlp":
        if "hidden_layer_sizes" in params:
            params["hidden_layer_sizes"] = tuple(params["hidden_layer_sizes"])
        return MlpPhasorRegressor(**params)
    return PhasorRegressor(**params)


def _gait_config(fsr_threshold: str | None, default=2.1):
    from vdga.gait import GaitConfig, parse_fsr_threshold

    thr = parse_fsr_threshold(fsr_threshold if fsr_threshold is not None else default)
    return GaitConfig(fsr_threshold=thr)


def _check_recs(recs: list[Path]) -> None:
    from vdga._errors import InputError

    for r in recs:
        if not r.exists():
            raise InputError(f"{r}: no such recording")


def _ground_mode(uses_ground: bool, ground_csv: list[Path], n_recs: int) -> str:
    from vdga._errors import InputError

    if not uses_ground:
        return "none"
    if ground_csv:
        if len(ground_csv) != n_recs:
            raise InputError(
                f"--ground-csv: give one per recording ({n_recs}), got {len(ground_csv)}"
            )
        return "csv"
    return "depth"


def _load_all(recs, mount, mode, ground_csv, show):
    walks = []
    for i, r in enumerate(recs):
        walks.append(
            load_walk(
                r,
                mount_path=mount,
                ground=mode,
                ground_csv=ground_csv[i] if mode == "csv" else None,
                progress=_stderr_progress(r.name, show),
            )
        )
    return walks


def _fmt_errors(d: dict) -> str:
    return (
        f"{d['mean']:+.1f} ± {d['std']:.1f}%  RMSE {d['rmse']:.1f}%  "
        f"within ±10%: {d['within_10']:.1f}%  (n={d['n']})"
    )


def register(app: typer.Typer) -> None:
    """Add this module's commands to the `vdga` app."""
    gait = typer.Typer(
        name="gait",
        help="Gait-phase models: fit on recordings, evaluate (thesis and honest protocols).\n\n"
        "Example: vdga gait fit walk1.bag walk2.bag --features imu+ground -o phase.json",
        no_args_is_help=True,
        rich_markup_mode=None,
    )
    app.add_typer(gait)

    recs_arg = typer.Argument(..., help="Recordings (ROS1 .bag, ROS2 folder, .mcap).")
    mount_opt = typer.Option(
        None,
        "--mount",
        help="Kalibr camchain-imucam.yaml (default: <stem>.mount.yaml beside each recording).",
    )
    csv_opt = typer.Option(
        [],
        "--ground-csv",
        help="ground.csv of `vdga process`, one per recording, instead of running the ground estimator.",
    )

    @gait.command("fit")
    def fit(
        recs: list[Path] = recs_arg,
        features: str = typer.Option(
            ...,
            "--features",
            help="imu (X_a) or imu+ground (X_b); more tokens: orient, quat, lags.",
        ),
        out: Path = typer.Option(..., "-o", "--out", help="Model file to write (JSON)."),  # noqa: B008
        mount: Path | None = mount_opt,
        fsr_threshold: str = typer.Option(
            "2.1",
            "--fsr-threshold",
            metavar="VOLTS|auto",
            help="Heel-strike threshold for the labels.",
        ),
        estimator: str = typer.Option(
            "general",
            "--estimator",
            help="general (boosted trees on donning-invariant walk-frame features + lags + phase-locked loop; generalises to other people), thesis (least squares on the phasor, dissertation 7.2.2) or causal (MLP on sensor-frame lags + phase-locked loop).",
        ),
        ground_csv: list[Path] = csv_opt,
        json_out: bool = typer.Option(False, "--json", help="Print the model's summary as JSON."),
    ) -> None:
        """Fit a phase model on FSR-labelled recordings and save it as JSON data.

        Example: vdga gait fit walk1.bag walk2.bag --features imu+ground --fsr-threshold auto -o phase.json
        """
        from vdga.cli._paths import atomic_output, check_output
        from vdga.gait import FeatureSpec, fit_phase_model, save_model
        from vdga.io import sidecar_mount_path

        _check_recs(recs)
        sidecars = [sidecar_mount_path(r) for r in recs] if mount is None else []
        check_output(out, *recs, mount, *sidecars, *ground_csv, what="phase model JSON")
        cfg = _gait_config(fsr_threshold)
        feats, reg, tracker = estimator_for(estimator, features)
        spec = FeatureSpec.parse(feats)
        mode = _ground_mode(spec.uses_ground, ground_csv, len(recs))
        show = sys.stderr.isatty() and not json_out
        walks = _load_all(recs, mount, mode, ground_csv, show)
        model = fit_phase_model(walks, features=feats, regressor=reg, config=cfg, tracker=tracker)
        model.meta["estimator"] = estimator
        with atomic_output(out) as tmp:
            save_model(tmp, model)
        summary = {
            "model": str(out),
            "features": model.features.name,
            "estimator": estimator,
            **model.meta,
        }
        if json_out:
            typer.echo(json.dumps(summary, indent=2))
        else:
            typer.echo(
                f"{out}: {estimator} phase model on {model.features.name} "
                f"({len(model.features.names)} predictors), {model.meta['n_samples']} samples, "
                f"{model.meta['n_strides']} strides ({model.meta['n_strides_excluded']} excluded)"
            )

    @gait.command("eval")
    def evaluate(
        recs: list[Path] = recs_arg,
        model_path: Path = typer.Option(..., "--model", help="Model from `vdga gait fit` (JSON)."),  # noqa: B008
        protocol: str = typer.Option(
            "honest",
            "--protocol",
            help="honest (new walks, or walk/block-wise refits) or thesis (random 60/30 sample split, refit).",
        ),
        mount: Path | None = mount_opt,
        fsr_threshold: str | None = typer.Option(
            None,
            "--fsr-threshold",
            metavar="VOLTS|auto",
            help="Threshold for the reference labels (default: the model's).",
        ),
        ground_csv: list[Path] = csv_opt,
        figure: Path | None = typer.Option(  # noqa: B008
            None, "--figure", help="Write the error histogram (dissertation Figure 29) to this PNG."
        ),
        json_out: bool = typer.Option(False, "--json", help="Print the results as JSON."),
    ) -> None:
        """Phase errors of a model on recordings, against FSR labels (and simulator truth).

        honest: recordings the model was not trained on are estimated causally by the saved
        model; if some were training walks, the model's configuration is refitted leaving one
        walk out (or, for one walk, contiguous blocks with a 2 s gap). thesis: the
        configuration is refitted on a random 60% of the pooled samples and tested on 30%
        (the dissertation's protocol; neighbouring samples leak, so it overstates accuracy).

        Example: vdga gait eval test_walk.bag --model phase.json --protocol honest --json
        """
        from functools import partial

        from vdga._errors import InputError
        from vdga.gait import fit_phase_model, load_model, run_protocol

        _check_recs(recs)
        if protocol not in ("thesis", "honest"):
            raise InputError(f"--protocol must be 'thesis' or 'honest', got {protocol!r}")
        if figure is not None:
            from vdga.cli._paths import check_output

            check_output(figure, *recs, model_path, mount, *ground_csv, option="--figure",
                         what="error histogram (PNG)")  # fmt: skip
        model = load_model(model_path)
        cfg = _gait_config(fsr_threshold, default=model.fsr_threshold)
        mode = _ground_mode(model.features.uses_ground, ground_csv, len(recs))
        show = sys.stderr.isatty() and not json_out
        walks = _load_all(recs, mount, mode, ground_csv, show)
        trained_on = set(model.meta.get("walks", []))
        overlap = [w.name for w in walks if w.name in trained_on]
        fit = partial(
            fit_phase_model, features=model.features, regressor=regressor_of(model),
            config=cfg, tracker=model.tracker,
        )  # fmt: skip
        if protocol == "honest" and not overlap:
            mode_txt = "saved model on walks it was not trained on"
            res = run_protocol(
                [], protocol="honest", fit=lambda ws, rows: model, config=cfg, test_walks=walks
            )
        elif protocol == "honest":
            mode_txt = (
                "refit: leave one walk out"
                if len(walks) > 1
                else "refit: contiguous blocks, 2 s gap"
            )
            res = run_protocol(walks, protocol="honest", fit=fit, config=cfg)
        else:
            mode_txt = "refit: random 60/30 sample split"
            res = run_protocol(walks, protocol="thesis", fit=fit, config=cfg)
        d = res.as_dict()
        d["mode"] = mode_txt
        d["model"] = str(model_path)
        d["features"] = model.features.name
        base = model.features.name.split("+lags")[0].replace("+orient", "")
        if protocol == "thesis" and base in DISSERTATION:
            d["dissertation_percent"] = DISSERTATION[base]
        if figure is not None:
            fig = _histogram({model.features.name: res.error})
            from vdga.cli._paths import atomic_output

            with atomic_output(figure) as tmp:
                fig.savefig(tmp)
            d["figure"] = str(figure)
        if json_out:
            typer.echo(json.dumps(d, indent=2, default=float))
            return
        typer.echo(f"{protocol} protocol ({mode_txt}), features {model.features.name}:")
        typer.echo(f"  phase error  {_fmt_errors(d['errors_percent'])}")
        if model.tracker is not None and protocol == "honest":
            typer.echo(f"  raw regression  {_fmt_errors(d['raw_errors_percent'])}")
        if "dissertation_percent" in d:
            p = d["dissertation_percent"]
            typer.echo(
                f"  dissertation  {p['mean']:+.1f} ± {p['std']:.1f}%  within ±10%: {p['within_10']:.1f}%"
            )
        for h, v in d["strike_prediction_ms"].items():
            if v.get("n"):
                typer.echo(
                    f"  next heel strike {float(h) * 1000:.0f} ms ahead: median |error| "
                    f"{v['median_abs_ms']:.1f} ms, mean {v['mean_ms']:+.1f} ms (n={v['n']})"
                )
        st = d["strike_timing_ms"]
        if st:
            typer.echo(
                f"  heel strikes vs truth: median |error| {st['median_abs_ms']:.1f} ms, "
                f"{st['n_missed']} missed, {st['n_false']} false"
            )


def _histogram(errors):
    from vdga.gait import plot_phase_error_histogram

    return plot_phase_error_histogram(errors)
