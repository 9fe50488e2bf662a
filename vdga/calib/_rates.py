"""Rates of the camera and the gyro: the time offset, the mount rotation, the smoothed gyro.

The closed-form start of the camera-IMU calibration (:class:`CameraImuCalibrator`): the time
offset from the rate magnitudes (they do not depend on the unknown rotation), then the
rotation and gyro bias from the time-aligned rates; and the smoothed gyro with its derivative
for the lever-arm terms of eq. 7.5.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from vdga._errors import CalibrationError
from vdga.calib._trajectory import CameraTrajectory

__all__ = ["align_rates", "estimate_time_offset"]


def estimate_time_offset(
    trajectory: CameraTrajectory,
    imu_t_s: np.ndarray,
    gyro_rad_s: np.ndarray,
    max_shift_s: float = 1.0,
) -> tuple[float, float]:
    """Time offset maximising the correlation of ``|omega_cam|(t)`` and ``|gyro|(t + offset)``.

    Rate magnitudes do not depend on the unknown rotation, so this needs nothing else. The
    raw gyro is used, never the fused orientation (which lags). Coarse search every 10 ms
    over +/- ``max_shift_s``, then every 1 ms around the peak, then a parabola through it.

    Parameters
    ----------
    trajectory : CameraTrajectory
        Camera motion on the camera clock (seconds).
    imu_t_s : ndarray, shape (M,)
        IMU stamps in seconds on the same origin, increasing.
    gyro_rad_s : ndarray, shape (M, 3)
    max_shift_s : float

    Returns
    -------
    offset_s : float
        Kalibr's ``timeshift_cam_imu`` (IMU stamp = camera stamp + offset).
    correlation : float
        Pearson correlation at the peak.
    """
    traj, t_imu, gyro, max_shift = trajectory, imu_t_s, gyro_rad_s, max_shift_s
    h = 0.005
    grids = [np.arange(a, b, h) for a, b in traj.span_s]
    g = np.concatenate(grids)
    seg = np.concatenate([np.full(gr.size, k) for k, gr in enumerate(grids)])
    mag_c = np.linalg.norm(traj.motion(g, seg).omega_c_rad_s, axis=1)
    mag_s = np.linalg.norm(gyro, axis=1)

    def corr_at(lags: np.ndarray) -> np.ndarray:
        out = np.full(lags.size, -np.inf)
        for i, lag in enumerate(lags):
            q = g + lag
            m = (q >= t_imu[0]) & (q <= t_imu[-1])
            if m.sum() < 100:
                continue
            a = mag_c[m]
            b = np.interp(q[m], t_imu, mag_s)
            a = a - a.mean()
            b = b - b.mean()
            den = np.sqrt((a @ a) * (b @ b))
            out[i] = (a @ b) / den if den > 0 else -np.inf
        return out

    coarse = np.arange(-max_shift, max_shift + 1e-12, 0.01)
    c = corr_at(coarse)
    if not np.isfinite(c).any():
        raise CalibrationError(
            "the IMU and camera time ranges do not overlap within "
            f"+/-{max_shift:g} s; is the IMU from the same recording?"
        )
    best = coarse[int(np.argmax(c))]
    fine = best + np.arange(-0.012, 0.012 + 1e-12, 0.001)
    cf = corr_at(fine)
    k = int(np.argmax(cf))
    lag = fine[k]
    if 0 < k < fine.size - 1 and np.isfinite(cf[k - 1 : k + 2]).all():
        # Parabolic interpolation of the peak between the millisecond samples.
        y0, y1, y2 = cf[k - 1 : k + 2]
        den = y0 - 2 * y1 + y2
        if den < 0:
            lag += 0.001 * 0.5 * (y0 - y2) / den
    return float(lag), float(cf[k])


def align_rates(
    omega_c_rad_s: np.ndarray, gyro_rad_s: np.ndarray, *, estimate_bias: bool = True
) -> tuple[Rotation, np.ndarray]:
    """Rotation R_cam_imu and gyro bias from time-aligned rates: ``omega_C = R (gyro - b)``.

    Kabsch (``Rotation.align_vectors``) alternated with the bias as the mean residual.

    Parameters
    ----------
    omega_c_rad_s : ndarray, shape (N, 3)
        Camera angular velocity in frame C.
    gyro_rad_s : ndarray, shape (N, 3)
        Gyro at the same instants, frame S.
    estimate_bias : bool

    Returns
    -------
    R_cam_imu : Rotation
    bias_rad_s : ndarray, shape (3,)
    """
    bias = np.zeros(3)
    R_cs = Rotation.identity()
    for _ in range(4 if estimate_bias else 1):
        R_cs, _ = Rotation.align_vectors(omega_c_rad_s, gyro_rad_s - bias)
        if estimate_bias:
            bias = np.mean(gyro_rad_s - R_cs.inv().apply(omega_c_rad_s), axis=0)
    return R_cs, bias


def _gyro_rates(
    t_s: np.ndarray, seg: np.ndarray, gyro: np.ndarray, window_s: float
) -> tuple[np.ndarray, np.ndarray]:
    """Smoothed angular velocity and its derivative from the gyro (frame S), per segment.

    Savitzky-Golay (cubic, ``window_s`` wide, as the dissertation differentiated its poses) on
    each run of samples of one segment. The lever-arm terms of eq. 7.5 use these rather than
    the camera's: the camera's angular acceleration is the second derivative of noisy poses,
    and noise in a regressor pulls its coefficient (the lever arm) toward zero.
    Runs shorter than the window keep the raw gyro and a zero derivative.
    """
    from scipy.signal import savgol_filter

    w = gyro.copy()
    a = np.zeros_like(gyro)
    dt = float(np.median(np.diff(t_s)))
    n = max(round(window_s / dt) | 1, 5)
    edges = np.flatnonzero(np.diff(seg) != 0) + 1
    for idx in np.split(np.arange(seg.size), edges):
        if idx.size < n:
            continue
        w[idx] = savgol_filter(gyro[idx], n, 3, axis=0)
        a[idx] = savgol_filter(gyro[idx], n, 3, deriv=1, delta=dt, axis=0)
    return w, a
