"""Calibration report: residual statistics (JSON) and the dissertation's Figure 22 (PNG)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vdga.calib._calibrator import CalibrationPrediction

__all__ = ["plot_prediction", "write_report"]


def plot_prediction(prediction: CalibrationPrediction, path: str | Path) -> Path:
    """Figure 22: measured (black) vs predicted (colour) IMU orientation, specific force and
    angular velocity, and the orientation error, as a PNG.

    Parameters
    ----------
    prediction : CalibrationPrediction
    path : str or Path
        Output PNG.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = prediction
    t = p.t_s - p.t_s[0]
    colors = ["tab:red", "tab:green", "tab:blue", "tab:orange"]
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), sharex=True)
    ax = axes[0, 0]
    if p.quat_meas_xyzw is not None:
        for k, name in enumerate("xyzw"):
            ax.plot(t, p.quat_pred_xyzw[:, k], color=colors[k], lw=2.0, label=f"q{name}")
            ax.plot(t, p.quat_meas_xyzw[:, k], color="k", lw=0.7)
        ax.legend(loc="upper right", ncol=4, fontsize=8)
    ax.set_title("IMU orientation q_WS (black: measured)")
    ax = axes[0, 1]
    for k, name in enumerate("xyz"):
        ax.plot(t, p.accel_pred_m_s2[:, k], color=colors[k], lw=2.0, label=f"a{name}")
        ax.plot(t, p.accel_meas_m_s2[:, k], color="k", lw=0.7)
    ax.set_ylabel("m/s$^2$")
    ax.set_title("specific force, frame S")
    ax.legend(loc="upper right", ncol=3, fontsize=8)
    ax = axes[1, 0]
    err = p.orientation_error_deg
    if err is not None:
        ax.plot(t, err, color="tab:purple", lw=1.0)
        ax.set_title(f"orientation error (MAE {np.mean(err):.2f} deg)")
    ax.set_ylabel("deg")
    ax.set_xlabel("time (s)")
    ax = axes[1, 1]
    for k, name in enumerate("xyz"):
        ax.plot(t, p.gyro_pred_rad_s[:, k], color=colors[k], lw=2.0, label=f"w{name}")
        ax.plot(t, p.gyro_meas_rad_s[:, k], color="k", lw=0.7)
    ax.set_ylabel("rad/s")
    ax.set_xlabel("time (s)")
    ax.set_title("angular velocity, frame S")
    ax.legend(loc="upper right", ncol=3, fontsize=8)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def write_report(summary: dict, prediction: CalibrationPrediction, directory: str | Path) -> dict:
    """Write ``calibration.json`` (the summary) and ``figure22_imu_prediction.png``.

    Returns
    -------
    dict
        ``{"json": path, "figure": path}`` as strings.
    """
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    jpath = d / "calibration.json"
    jpath.write_text(json.dumps(summary, indent=2) + "\n")
    fpath = plot_prediction(prediction, d / "figure22_imu_prediction.png")
    return {"json": str(jpath), "figure": str(fpath)}
