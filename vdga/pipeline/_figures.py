"""The dissertation's Figures 26-29 for one recording (matplotlib, Agg backend, PNG)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from vdga.ground import STATUS_CODES

if TYPE_CHECKING:
    from vdga.pipeline._gait_stage import GaitStage
    from vdga.pipeline._metrics import FrameErrors
    from vdga.pipeline._spill import SpillColumns

__all__ = ["cycle_profile", "write_figures"]

_XYZ = (("x", "tab:red"), ("y", "tab:green"), ("z", "tab:blue"))
#: Most frames Figure 28's scatter draws (a 30-minute walk at 45 fps has 81,000).
_SCATTER_POINTS = 100_000
#: Subplot margins (figure fractions) of every figure; a figure may change some.
_MARGINS = {"left": 0.12, "right": 0.97, "bottom": 0.08, "top": 0.95, "hspace": 0.1}


def cycle_profile(
    phase: np.ndarray, values: np.ndarray, bins: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mean and std of ``values`` (N,) in ``bins`` equal bins of the gait cycle.

    Returns
    -------
    centre_pct : (bins,) bin centres, % of the cycle
    mean, std : (bins,) NaN for empty bins
    """
    from vdga.pipeline._gait_stage import PhaseProfile

    return PhaseProfile(bins).add(phase, values).result()


def _plot_band(ax, profile, color, label):
    c, m, s = profile
    ax.plot(c, m, color=color, label=label)
    ax.fill_between(c, m - s, m + s, color=color, alpha=0.2, linewidth=0)


def _band(ax, phase, values, bins, color, label):
    _plot_band(ax, cycle_profile(phase, values, bins), color, label)


def write_figures(
    folder: Path,
    *,
    title: str,
    bins: int,
    gait: GaitStage,
    frames: SpillColumns,
    frame_errors: FrameErrors | None,
) -> list[str]:
    """Write the figures this recording allows; returns their file names.

    Figures 26-27 come from the gait stage's across-the-cycle profiles (accumulated a
    segment at a time), Figure 28 from the per-frame columns (``frames``, after the tilt
    correction) and the gait stage's phase at each frame, with the angle to the true normal
    from ``frame_errors``; Figure 29 from the phase errors of the test part.
    """
    # Figure objects drawn by the Agg canvas directly: no pyplot (its import and figure
    # manager cost ~0.2-0.4 s a run and nothing here is shown on screen).
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    folder.mkdir(parents=True, exist_ok=True)
    g = gait.result_
    profiles = g.get("profiles") or {}
    written: list[str] = []

    def figure(size, **margins):
        # Fixed margins instead of a layout engine: with one, savefig draws every figure twice
        # (layout, then pixels); these leave room for the titles, labels and tick labels.
        fig = Figure(figsize=size)
        FigureCanvasAgg(fig)
        fig.subplots_adjust(**(_MARGINS | margins))
        return fig

    def save(fig, name):
        fig.savefig(folder / name, dpi=110)
        written.append(name)

    if "voltage" in profiles:
        fig = figure((6, 3.5), bottom=0.14, top=0.91)
        ax = fig.subplots()
        _plot_band(ax, profiles["voltage"].result(), "tab:orange", "FSR voltage (mean ± std)")
        ax.set(xlabel="gait cycle [%]", ylabel="voltage [V]", xlim=(0, 100),
               title=f"Fig. 26 — FSR across the gait cycle ({title})")  # fmt: skip
        ax.legend(loc="upper right")
        save(fig, "fig26_fsr_cycle.png")
    if "gyro_x" in profiles:
        fig = figure((6, 6))
        a1, a2 = fig.subplots(2, 1, sharex=True)
        for axis, color in _XYZ:
            _plot_band(a1, profiles[f"gyro_{axis}"].result(), color, f"ω_{axis}")
            _plot_band(a2, profiles[f"accel_{axis}"].result(), color, f"s_{axis}")
        a1.set(
            ylabel="angular velocity [rad/s]",
            title=f"Fig. 27 — IMU across the gait cycle ({title})",
        )
        a2.set(ylabel="specific force [m/s²]", xlabel="gait cycle [%]", xlim=(0, 100))
        a1.legend(loc="upper right", ncols=3)
        a2.legend(loc="upper right", ncols=3)
        save(fig, "fig27_imu_cycle.png")
    fp_store = gait.frame_phase
    if fp_store is not None and fp_store.n == frames.n and fp_store.n:
        fphase = fp_store.column("phase")
        nw = frames.column("normal_w")
        ok = (frames.column("status") == STATUS_CODES["ok"]) & np.all(np.isfinite(nw), axis=1)
        if ok.sum() >= 2:
            mean_n = nw[ok].mean(axis=0)
            mean_n /= np.linalg.norm(mean_n)
            err = np.full(nw.shape[0], np.nan)
            cross = np.linalg.norm(np.cross(nw[ok], mean_n), axis=1)
            err[ok] = np.degrees(np.arctan2(cross, nw[ok] @ mean_n))
            fig = figure((6, 6))
            a1, a2 = fig.subplots(2, 1, sharex=True)
            # At most _SCATTER_POINTS frames drawn (evenly), so that the figure's own copies
            # do not grow with the recording; the band below uses every frame.
            show = np.flatnonzero(ok)
            show = show[:: -(-show.size // _SCATTER_POINTS)]
            p = fphase[show] * 100.0
            for i, (axis, color) in enumerate(_XYZ):
                a1.plot(p, nw[show, i], ".", ms=2, color=color, alpha=0.4, label=f"n_{axis}")
            a1.set(ylabel="world normal", ylim=(-0.3, 1.1),
                   title=f"Fig. 28 — ground normal across the gait cycle ({title})")  # fmt: skip
            a1.legend(loc="center right", ncols=3, markerscale=4)
            _band(a2, fphase, err, bins, "tab:purple", "angle to the mean normal")
            errors = frame_errors
            if errors is not None and errors.store is not None:
                truth_err = errors.store.column("normal_err_deg")
                if np.isfinite(truth_err).any():
                    _band(a2, fphase, truth_err, bins, "black", "angle to the true normal")
            a2.set(xlabel="gait cycle [%]", ylabel="error [deg]", xlim=(0, 100))
            a2.legend(loc="upper right")
            save(fig, "fig28_normal_cycle.png")
    errors = g.get("phase_errors")
    if errors:
        from vdga.gait import plot_phase_error_histogram

        fig = figure((6.0, 3.6), bottom=0.14, top=0.91)
        plot_phase_error_histogram(errors, ax=fig.subplots())
        fig.axes[0].set_title(f"Fig. 29 — phase error on the test part ({title})", fontsize=10)
        save(fig, "fig29_phase_error_hist.png")
    return written
