"""The accelerometer-bias file: ``accelerometer_bias_m_s2`` of an IMU, frame S, m/s^2.

Kalibr's ``imu.yaml`` holds noise densities and random walks but no bias values, so vdga keeps
the turn-on bias of a device in a small YAML of its own::

    accelerometer_bias_m_s2: [bx, by, bz]          # subtract from the measured specific force
    accelerometer_bias_sigma_m_s2: [sx, sy, sz]    # optional, 1-sigma
    source: "vdga calibrate-accel: 12 static poses" # optional, free text

``vdga calibrate-accel`` writes it from a recording of the unit resting in several
orientations; the world-frame ground plane uses it (see ``vdga.geometry.TiltBiasCorrector``),
because on a straight walk the accelerometer bias cannot be told from a tilt of the floor.
Read with ``yaml.safe_load`` only.
"""

from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np

from vdga._errors import ConfigError
from vdga.conventions import MAX_ACCEL_BIAS_M_S2
from vdga.io._kalibr import _load, _numbers

__all__ = ["MAX_ACCEL_BIAS_M_S2", "read_accel_bias", "write_accel_bias"]


def read_accel_bias(path: str | Path) -> tuple[np.ndarray, np.ndarray | None]:
    """Read an accelerometer-bias file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    bias_m_s2 : ndarray, shape (3,)
        Bias in frame S, m/s^2 (measured = true specific force + bias).
    sigma_m_s2 : ndarray, shape (3,), or None
        Its 1-sigma uncertainty when the file gives one.

    Raises
    ------
    ConfigError
        Naming the file and key: missing file or key, not 3 finite numbers, or a bias over
        2 m/s^2 (a unit mistake: the file is in m/s^2, not mg or g).
    """
    path = Path(path)
    data = _load(path, "accelerometer-bias")
    if "accelerometer_bias_m_s2" not in data:
        raise ConfigError(
            f"{path}: missing key 'accelerometer_bias_m_s2' (3 numbers, m/s^2, IMU frame S)"
        )
    bias = np.array(_numbers(path, "accelerometer_bias_m_s2", data["accelerometer_bias_m_s2"], 3))
    if np.max(np.abs(bias)) > MAX_ACCEL_BIAS_M_S2:
        raise ConfigError(
            f"{path}: accelerometer_bias_m_s2 = {bias.tolist()} exceeds {MAX_ACCEL_BIAS_M_S2} m/s^2; "
            "the file must hold m/s^2 (not mg or g)"
        )
    sigma = None
    if data.get("accelerometer_bias_sigma_m_s2") is not None:
        sigma = np.array(
            _numbers(
                path, "accelerometer_bias_sigma_m_s2", data["accelerometer_bias_sigma_m_s2"], 3
            )
        )
        if np.any(sigma < 0):
            raise ConfigError(f"{path}: accelerometer_bias_sigma_m_s2 must be >= 0")
    return bias, sigma


def write_accel_bias(
    path: str | Path,
    bias_m_s2,
    *,
    sigma_m_s2=None,
    source: str | None = None,
) -> None:
    """Write an accelerometer-bias file (see the module docstring for its keys).

    Parameters
    ----------
    path : str or Path
    bias_m_s2 : array-like, shape (3,)
        Bias in frame S, m/s^2.
    sigma_m_s2 : array-like, shape (3,), optional
        1-sigma uncertainty, m/s^2.
    source : str, optional
        How it was obtained (free text).

    Raises
    ------
    ConfigError
        Naming the file: the bias is not 3 finite numbers or exceeds
        :data:`MAX_ACCEL_BIAS_M_S2` (what :func:`read_accel_bias` would refuse); nothing is
        written then.

    Notes
    -----
    Written through a temporary file in the same folder and :func:`os.replace`: a reader
    never sees half a file, and a failed write leaves an older file as it was.
    """
    import yaml

    b = np.asarray(bias_m_s2, dtype=float).reshape(-1)
    if b.shape != (3,) or not np.all(np.isfinite(b)):
        raise ConfigError(f"{path}: the bias must be 3 finite numbers, got {bias_m_s2!r}")
    if np.max(np.abs(b)) > MAX_ACCEL_BIAS_M_S2:
        raise ConfigError(
            f"{path}: bias {[round(float(v), 4) for v in b]} m/s^2 exceeds "
            f"{MAX_ACCEL_BIAS_M_S2} m/s^2 (read_accel_bias would refuse it); the bias must be "
            "in m/s^2, not mg or g"
        )
    data: dict = {"accelerometer_bias_m_s2": [float(v) for v in b]}
    if sigma_m_s2 is not None:
        data["accelerometer_bias_sigma_m_s2"] = [
            float(v) for v in np.asarray(sigma_m_s2, float).reshape(3)
        ]
    if source:
        data["source"] = str(source)
    head = (
        "# Accelerometer bias of the IMU, frame S, m/s^2 (measured = true + bias). "
        "Written by vdga.\n"
    )
    text = yaml.safe_dump(data, default_flow_style=None, sort_keys=False, width=200)
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{uuid.uuid4().hex[:8]}.tmp")
    try:
        tmp.write_text(head + text, encoding="utf-8")
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
