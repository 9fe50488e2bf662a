"""The dissertation's Figures 26-29 for one recording (matplotlib, Agg backend, PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from vdga.pipeline._frames import STATUS_CODES

if TYPE_CHECKING:
    from vdga.pipeline._process import _Run

__all__ = ["cycle_profile", "write_figures"]

_XYZ = (("x", "tab:red"), ("y", "tab:green"), ("z", "tab:blue"))


def cycle_profile(
    phase: np.ndarray, values: np.ndarray, bins: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and std of ``values`` (N,) in ``bins`` equal bins of the gait cycle.

    Returns
    -------
    centre_pct : (bins,) bin centres, % of the cycle
    mean, std : (bins,) NaN for empty bins
    """
    ok = np.isfinite(phase) & np.isfinite(values)
    k = np.minimum((phase[ok] * bins).astype(int), bins - 1)
    v = values[ok]
    cnt = np.bincount(k, minlength=bins).astype(float)
    s1 = np.bincount(k, weights=v, minlength=bins)
    s2 = np.bincount(k, weights=v * v, minlength=bins)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = s1 / cnt
        std = np.sqrt(np.maximum(s2 / cnt - mean**2, 0.0))
    centre = (np.arange(bins) + 0.5) * 100.0 / bins
    return centre, mean, std


def _band(ax, phase, values, bins, color, label):
    c, m, s = cycle_profile(phase, values, bins)
    ax.plot(c, m, color=color, label=label)
    ax.fill_between(c, m - s, m + s, color=color, alpha=0.2, linewidth=0)


def write_figures(run: _Run, folder: Path) -> list[str]:
    """Write the figures this recording allows; returns their file names."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    bins = run.config.pipeline.phase_bins
    g = run.gait
    written: list[str] = []
    phase = g.get("phase_ref")
    has_phase = phase is not None and np.isfinite(phase).any()
    title = run.recording.name

    def save(fig, name):
        fig.savefig(folder / name, dpi=110)
        plt.close(fig)
        written.append(name)

    if has_phase and run.fsr is not None:
        from vdga.pipeline._gait_stage import fsr_voltage_at

        # The voltage at the gait rows, made here (the gait stage does not keep it).
        voltage = fsr_voltage_at(run, g["phase_t"])
        fig, ax = plt.subplots(figsize=(6, 3.5), layout="constrained")
        _band(ax, phase, voltage, bins, "tab:orange", "FSR voltage (mean ± std)")
        del voltage
        ax.set(xlabel="gait cycle [%]", ylabel="voltage [V]", xlim=(0, 100),
               title=f"Fig. 26 — FSR across the gait cycle ({title})")  # fmt: skip
        ax.legend(loc="upper right")
        save(fig, "fig26_fsr_cycle.png")
    if has_phase and run.imu is not None:
        fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 6), sharex=True, layout="constrained")
        for i, (axis, color) in enumerate(_XYZ):
            _band(a1, phase, run.imu["gyro"][:, i], bins, color, f"ω_{axis}")
            _band(a2, phase, run.imu["accel"][:, i], bins, color, f"s_{axis}")
        a1.set(
            ylabel="angular velocity [rad/s]",
            title=f"Fig. 27 — IMU across the gait cycle ({title})",
        )
        a2.set(ylabel="specific force [m/s²]", xlabel="gait cycle [%]", xlim=(0, 100))
        a1.legend(loc="upper right", ncols=3)
        a2.legend(loc="upper right", ncols=3)
        save(fig, "fig27_imu_cycle.png")
    fr = run.frames.arrays()
    fphase = g.get("frame_phase")
    if fphase is not None and fr["stamp_ns"].size:
        nw = fr["normal_w"]
        ok = (fr["status"] == STATUS_CODES["ok"]) & np.all(np.isfinite(nw), axis=1)
        if ok.sum() >= 2:
            mean_n = nw[ok].mean(axis=0)
            mean_n /= np.linalg.norm(mean_n)
            err = np.full(nw.shape[0], np.nan)
            cross = np.linalg.norm(np.cross(nw[ok], mean_n), axis=1)
            err[ok] = np.degrees(np.arctan2(cross, nw[ok] @ mean_n))
            fig, (a1, a2) = plt.subplots(2, 1, figsize=(6, 6), sharex=True, layout="constrained")
            p = fphase * 100.0
            for i, (axis, color) in enumerate(_XYZ):
                a1.plot(p[ok], nw[ok, i], ".", ms=2, color=color, alpha=0.4, label=f"n_{axis}")
            a1.set(ylabel="world normal", ylim=(-0.3, 1.1),
                   title=f"Fig. 28 — ground normal across the gait cycle ({title})")  # fmt: skip
            a1.legend(loc="center right", ncols=3, markerscale=4)
            _band(a2, fphase, err, bins, "tab:purple", "angle to the mean normal")
            truth_err = getattr(run, "normal_error_truth_deg", None)
            if truth_err is not None and np.isfinite(truth_err).any():
                _band(a2, fphase, truth_err, bins, "black", "angle to the true normal")
            a2.set(xlabel="gait cycle [%]", ylabel="error [deg]", xlim=(0, 100))
            a2.legend(loc="upper right")
            save(fig, "fig28_normal_cycle.png")
    errors = g.get("phase_errors")
    if errors:
        from vdga.gait import plot_phase_error_histogram

        fig = plot_phase_error_histogram(errors)
        fig.axes[0].set_title(f"Fig. 29 — phase error on the test part ({title})", fontsize=10)
        fig.tight_layout()
        save(fig, "fig29_phase_error_hist.png")
    return written
