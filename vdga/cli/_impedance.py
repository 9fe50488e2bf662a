"""`vdga impedance` commands: ankle impedance from angle/torque records.

Input format (decided here, documented in docs/impedance.md): a ``.npz`` file of named 1-D
float arrays (read with ``allow_pickle=False``), or a ``.csv`` file with one header row of
column names (comma separated, lines starting with ``#`` ignored). The angle column is in
rad, the torque column in N m; the rate comes from ``--rate-hz`` or, failing that, from a time
column (``--time-key``, s). ``tv`` takes 2-D arrays (trials x samples) from a ``.npz``.
"""

from __future__ import annotations

import json
from pathlib import Path

import typer

__all__ = ["load_table", "register"]


def load_table(path: Path) -> dict:
    """Read a ``.npz`` (no pickle) or header-row ``.csv`` file into ``{name: ndarray}``.

    Raises
    ------
    vdga.InputError
        Missing file, unknown suffix, unreadable content.
    """
    import zipfile

    import numpy as np

    from vdga._errors import InputError

    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    suffix = path.suffix.lower()
    try:
        if suffix == ".npz":
            d = np.load(path, allow_pickle=False)
            if not isinstance(d, np.lib.npyio.NpzFile):  # a .npy (one array) named .npz
                raise InputError(
                    f"{path}: a single .npy array, not a .npz of named arrays (save with "
                    "np.savez(path, angle_rad=..., torque_nm=...))"
                )
            with d:
                return {k: d[k] for k in d.files}
        if suffix == ".csv":
            arr = np.genfromtxt(path, delimiter=",", names=True, comments="#", dtype=np.float64)
            if arr.dtype.names is None:
                raise InputError(f"{path}: expected a header row of column names")
            return {k: np.atleast_1d(arr[k]) for k in arr.dtype.names}
    except InputError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        # corrupt or truncated zip, object arrays, ragged CSV
        raise InputError(f"{path}: cannot read (damaged or truncated?): {exc}") from None
    raise InputError(f"{path}: expected a .npz or .csv file, got {suffix or 'no suffix'!r}")


def _column(table: dict, key: str, path: Path):
    import numpy as np

    from vdga._errors import InputError

    if key not in table:
        raise InputError(f"{path}: no array {key!r}; available: {', '.join(sorted(table))}")
    try:
        arr = np.asarray(table[key], dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(
            f"{path}: array {key!r} is not numeric (dtype {table[key].dtype}); expected numbers"
        ) from None
    if arr.size == 0:
        raise InputError(f"{path}: array {key!r} has no samples")
    return arr


def _pair(table: dict, angle_key: str, torque_key: str, path: Path):
    """The angle and torque arrays, refused unless they have the same shape (cutting the
    longer one would pair samples that were not recorded together)."""
    from vdga._errors import InputError

    angle = _column(table, angle_key, path)
    torque = _column(table, torque_key, path)
    if angle.shape != torque.shape:
        raise InputError(
            f"{path}: {angle_key!r} has shape {angle.shape} but {torque_key!r} {torque.shape}: "
            "expected one torque sample per angle sample"
        )
    return angle, torque


def _finite_option(name: str, value: float | None, *, positive: bool) -> None:
    import math

    from vdga._errors import InputError

    if value is not None and not (math.isfinite(value) and (value > 0 or (not positive and value == 0))):
        need = "a positive" if positive else "a non-negative"
        raise InputError(f"{name} must be {need} finite number, got {value}")


def _rate(table: dict, rate_hz: float | None, time_key: str, path: Path) -> float:
    import numpy as np

    from vdga._errors import InputError

    if rate_hz is not None:
        _finite_option("--rate-hz", rate_hz, positive=True)
        return rate_hz
    if time_key not in table:
        raise InputError(f"{path}: give --rate-hz (no time array {time_key!r} to derive it from)")
    t = np.asarray(table[time_key], dtype=np.float64)
    dt = np.diff(t)
    if t.size == 0:
        raise InputError(f"{path}: time array {time_key!r} has no samples")
    if t.ndim != 1 or dt.size == 0 or not np.all(dt > 0):
        raise InputError(f"{path}: time array {time_key!r} is not strictly increasing")
    return float(1.0 / np.median(dt))


def _emit(result: dict, as_json: bool, lines: list[str]) -> None:
    if as_json:
        typer.echo(json.dumps(result, indent=2))
    else:
        for line in lines:
            typer.echo(line)


def register(app: typer.Typer) -> None:
    """Add this module's commands to the `vdga` app."""
    imp = typer.Typer(
        name="impedance",
        help="Ankle mechanical impedance (stiffness K, damping B, inertia I) from angle/torque "
        "records.\n\nExample: vdga impedance simulate sim.npz && vdga impedance fit sim.npz",
        no_args_is_help=True,
        rich_markup_mode=None,
    )
    app.add_typer(imp)

    @imp.command("fit")
    def fit(
        data: Path = typer.Argument(..., help="Record: .npz of named arrays or header-row .csv."),  # noqa: B008
        angle_key: str = typer.Option("angle_rad", help="Angle array/column, rad."),
        torque_key: str = typer.Option("torque_nm", help="Torque array/column, N m."),
        rate_hz: float = typer.Option(None, help="Sampling rate (default: from --time-key)."),
        time_key: str = typer.Option("t", help="Time array/column, s (used without --rate-hz)."),
        model: str = typer.Option("parametric", help="parametric (K, B, I least squares) | irf."),
        lowpass_hz: float = typer.Option(40.0, help="Parametric pre-filter cut-off (0 = off)."),
        outlier_sd: float = typer.Option(None, help="Parametric outlier rejection, in SDs (2.5)."),
        irf_length_s: float = typer.Option(0.04, help="IRF half-length, s."),
        start_s: float = typer.Option(0.0, help="Use data from this time on, s."),
        duration_s: float = typer.Option(None, help="Use this many seconds (default: all)."),
        as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    ) -> None:
        """Fit ankle impedance to one perturbation record.

        Example: vdga impedance fit ../shared/data/reklab_ankle/z_df2.npz --angle-key
        position_rad --model irf --json
        """

        from vdga._errors import InputError
        from vdga.impedance import IrfImpedance, SecondOrderImpedance

        _finite_option("--start-s", start_s, positive=False)
        _finite_option("--duration-s", duration_s, positive=True)
        table = load_table(data)
        angle, torque = _pair(table, angle_key, torque_key, data)
        rate = _rate(table, rate_hz, time_key, data)
        i0 = max(0, round(start_s * rate))
        i1 = angle.size if duration_s is None else i0 + round(duration_s * rate)
        angle, torque = angle[i0:i1], torque[i0:i1]
        if model == "parametric":
            est = SecondOrderImpedance(lowpass_hz=lowpass_hz or None, outlier_sd=outlier_sd)
        elif model == "irf":
            est = IrfImpedance(irf_length_s=irf_length_s)
        else:
            raise InputError(f"--model must be 'parametric' or 'irf', got {model!r}")
        if not as_json:
            typer.echo(f"fitting {model} model to {angle.size} samples at {rate:g} Hz", err=True)
        est.estimate(angle, torque, rate_hz=rate)
        result = {
            "file": str(data),
            "model": model,
            "samples": int(angle.size),
            "rate_hz": rate,
            "stiffness_nm_per_rad": est.stiffness_nm_per_rad_,
            "damping_nms_per_rad": est.damping_nms_per_rad_,
            "inertia_kgm2": est.inertia_kgm2_,
            "vaf_percent": est.vaf_,
        }
        if model == "parametric":
            result["offset_nm"] = est.offset_nm_
            result["outliers"] = est.n_outliers_
        else:
            result["irf_lags_s"] = est.irf_lags_s_.tolist()
            result["irf_nm_per_rad"] = est.irf_nm_per_rad_.tolist()
        _emit(result, as_json, [
            f"K = {est.stiffness_nm_per_rad_:.2f} N m/rad",
            f"B = {est.damping_nms_per_rad_:.4f} N m s/rad",
            f"I = {est.inertia_kgm2_:.5f} kg m^2",
            f"VAF = {est.vaf_:.1f} %",
        ])  # fmt: skip

    @imp.command("tv")
    def tv(
        data: Path = typer.Argument(..., help=".npz with (trials, samples) angle and torque."),  # noqa: B008
        angle_key: str = typer.Option("angle_rad", help="Angle array (trials, samples), rad."),
        torque_key: str = typer.Option("torque_nm", help="Torque array (trials, samples), N m."),
        rate_hz: float = typer.Option(None, help="Sampling rate (default: from --time-key)."),
        time_key: str = typer.Option("t", help="Time array (samples,), s."),
        window_s: float = typer.Option(0.05, help="Time-bin width, s."),
        lowpass_hz: float = typer.Option(40.0, help="Pre-filter cut-off (0 = off)."),
        as_json: bool = typer.Option(False, "--json", help="Print the result as JSON."),
    ) -> None:
        """Time-varying K(t), B(t), I(t) over event-aligned repeated trials (ensemble LS).

        Example: vdga impedance simulate ens.npz --trials 60 && vdga impedance tv ens.npz
        """

        from vdga.impedance import EnsembleTimeVaryingImpedance

        table = load_table(data)
        angle, torque = _pair(table, angle_key, torque_key, data)
        rate = _rate(table, rate_hz, time_key, data)
        est = EnsembleTimeVaryingImpedance(window_s=window_s, lowpass_hz=lowpass_hz or None)
        est.estimate(angle, torque, rate_hz=rate)
        result = {
            "file": str(data),
            "trials": int(angle.shape[0]),
            "rate_hz": rate,
            "time_s": est.time_s_.tolist(),
            "stiffness_nm_per_rad": est.stiffness_nm_per_rad_.tolist(),
            "damping_nms_per_rad": est.damping_nms_per_rad_.tolist(),
            "inertia_kgm2": est.inertia_kgm2_.tolist(),
            "vaf_percent": est.vaf_.tolist(),
        }
        lines = ["t_s,K_nm_per_rad,B_nms_per_rad,I_kgm2,vaf_percent"] + [
            f"{t:.4f},{k:.2f},{b:.4f},{i:.5f},{v:.1f}"
            for t, k, b, i, v in zip(
                est.time_s_, est.stiffness_nm_per_rad_, est.damping_nms_per_rad_,
                est.inertia_kgm2_, est.vaf_, strict=True,
            )
        ]  # fmt: skip
        _emit(result, as_json, lines)

    @imp.command("simulate")
    def simulate(
        out: Path = typer.Argument(..., help="File to write: .npz or .csv (1-D records only)."),  # noqa: B008
        stiffness: float = typer.Option(
            120.0, help="True K, N m/rad (single record; --trials uses a stance K(t) profile)."
        ),
        damping: float = typer.Option(0.8, help="True B, N m s/rad."),
        inertia: float = typer.Option(0.015, help="True I, kg m^2."),
        duration_s: float = typer.Option(20.0, help="Record length, s (per trial with --trials)."),
        rate_hz: float = typer.Option(1000.0, help="Sampling rate."),
        noise_nm: float = typer.Option(0.3, help="Torque noise SD, N m."),
        trials: int = typer.Option(0, help="Simulate this many stance trials with K(t) instead."),
        seed: int = typer.Option(0, help="Random seed."),
    ) -> None:
        """Write a simulated ankle perturbation record with known impedance.

        Example: vdga impedance simulate sim.csv --stiffness 150 --duration-s 10
        """
        import numpy as np

        from vdga._errors import InputError
        from vdga.cli._paths import atomic_output, check_output
        from vdga.impedance import simulate_ankle, simulate_ankle_ensemble

        if out.suffix.lower() not in (".npz", ".csv"):
            raise InputError(f"{out}: expected a .npz or .csv output file")
        check_output(out, option="OUT", what="record")
        if trials:
            if out.suffix.lower() != ".npz":
                raise InputError(f"{out}: an ensemble (--trials) is written as .npz only")
            ens = simulate_ankle_ensemble(
                n_trials=trials, rate_hz=rate_hz, damping_nms_per_rad=damping,
                inertia_kgm2=inertia, torque_noise_nm=noise_nm, random_state=seed,
            )  # fmt: skip
            with atomic_output(out) as tmp:
                np.savez(tmp, t=ens.t_s, angle_rad=ens.angle_rad, torque_nm=ens.torque_nm,
                         true_stiffness_nm_per_rad=ens.stiffness_nm_per_rad)  # fmt: skip
            typer.echo(f"wrote {out}: {trials} trials x {ens.t_s.size} samples", err=True)
            return
        rec = simulate_ankle(
            stiffness_nm_per_rad=stiffness, damping_nms_per_rad=damping, inertia_kgm2=inertia,
            duration_s=duration_s, rate_hz=rate_hz, torque_noise_nm=noise_nm, random_state=seed,
        )  # fmt: skip
        cols = {"t": rec.t_s, "angle_rad": rec.angle_rad, "torque_nm": rec.torque_nm}
        with atomic_output(out) as tmp:
            if out.suffix.lower() == ".npz":
                np.savez(tmp, **cols)
            else:
                np.savetxt(tmp, np.column_stack(list(cols.values())), delimiter=",",
                           header=",".join(cols), comments="", fmt="%.9g")  # fmt: skip
        typer.echo(f"wrote {out}: {rec.t_s.size} samples at {rate_hz:g} Hz", err=True)
