"""Family base class of the impedance estimators and the shared signal processing."""

from __future__ import annotations

from abc import abstractmethod

import numpy as np
from scipy import signal

from vdga._errors import ConfigError
from vdga.base import Estimator

__all__ = ["ImpedanceEstimator", "derivatives", "prefilter", "vaf_percent"]


class ImpedanceEstimator(Estimator):
    """Base of ankle-impedance estimators: ``estimate(angle_rad, torque_nm, *, rate_hz)``.

    Every estimator of the family takes an ankle angle (rad) and the torque about the same
    axis (N m) sampled at ``rate_hz`` and sets at least ``stiffness_nm_per_rad_`` and
    ``vaf_`` (percent variance of the torque accounted for by the model).
    """

    @abstractmethod
    def estimate(self, angle_rad, torque_nm, *, rate_hz: float) -> ImpedanceEstimator:
        """Identify the impedance from angle and torque; return ``self``."""


def prefilter(
    x: np.ndarray,
    rate_hz: float,
    *,
    lowpass_hz: float | None,
    highpass_hz: float | None = None,
    order: int = 4,
) -> np.ndarray:
    """Zero-phase Butterworth low-/band-pass along the last axis (``sosfiltfilt``).

    Zero phase matters: the same filter applied to angle and torque keeps their linear
    relation unchanged, and no delay enters the derivatives.

    Parameters
    ----------
    x : ndarray (..., N)
        Signals (any unit).
    rate_hz : float
        Sampling rate.
    lowpass_hz, highpass_hz : float or None
        Cut-offs; ``None`` skips that side (both None returns ``x``).
    order : int
        Butterworth order (per pass).

    Returns
    -------
    ndarray (..., N)
    """
    nyq = rate_hz / 2
    for name, f in (("lowpass_hz", lowpass_hz), ("highpass_hz", highpass_hz)):
        if f is not None and not 0 < f < nyq:
            raise ConfigError(f"{name}={f} must be in (0, {nyq:g}) Hz (half of rate_hz)")
    if lowpass_hz and highpass_hz:
        if highpass_hz >= lowpass_hz:
            raise ConfigError(f"highpass_hz={highpass_hz} must be below lowpass_hz={lowpass_hz}")
        sos = signal.butter(order, [highpass_hz, lowpass_hz], "bandpass", fs=rate_hz, output="sos")
    elif lowpass_hz:
        sos = signal.butter(order, lowpass_hz, "lowpass", fs=rate_hz, output="sos")
    elif highpass_hz:
        sos = signal.butter(order, highpass_hz, "highpass", fs=rate_hz, output="sos")
    else:
        return x
    return signal.sosfiltfilt(sos, x, axis=-1)


def derivatives(
    x: np.ndarray,
    rate_hz: float,
    *,
    method: str = "gradient",
    savgol_window: int = 11,
    savgol_order: int = 5,
) -> tuple[np.ndarray, np.ndarray]:
    """First and second time derivatives along the last axis.

    Parameters
    ----------
    x : ndarray (..., N)
        Angle, rad.
    rate_hz : float
        Sampling rate.
    method : {"gradient", "savgol"}
        ``gradient``: central differences (``numpy.gradient``) applied twice, fine on
        pre-filtered data; ``savgol``: Savitzky-Golay derivatives (the dissertation's 11-sample
        window, 5th-order polynomial), which also smooth.
    savgol_window, savgol_order : int
        Savitzky-Golay settings.

    Returns
    -------
    velocity, acceleration : ndarray (..., N)
        rad/s and rad/s^2.
    """
    dt = 1.0 / rate_hz
    if method == "gradient":
        v = np.gradient(x, dt, axis=-1)
        return v, np.gradient(v, dt, axis=-1)
    if method == "savgol":
        if savgol_window % 2 == 0 or savgol_window <= savgol_order:
            raise ConfigError(
                f"savgol_window={savgol_window} must be odd and larger than "
                f"savgol_order={savgol_order}"
            )
        kw = dict(window_length=savgol_window, polyorder=savgol_order, delta=dt, axis=-1)
        return signal.savgol_filter(x, deriv=1, **kw), signal.savgol_filter(x, deriv=2, **kw)
    raise ConfigError(f"derivative method must be 'gradient' or 'savgol', got {method!r}")


def vaf_percent(measured: np.ndarray, predicted: np.ndarray) -> float:
    """Variance accounted for, percent: ``100 (1 - var(measured - predicted) / var(measured))``."""
    var = float(np.var(measured))
    if var == 0.0:
        return float("nan")
    return 100.0 * (1.0 - float(np.var(measured - predicted)) / var)
