"""Small configs for the simulator tests (noise-free variants, short walks)."""

from __future__ import annotations

import dataclasses

from vdga.sim import WalkConfig


def quiet_config(**kw) -> WalkConfig:
    """A walk whose IMU has no noise, no bias and no orientation error."""
    cfg = WalkConfig(**{"duration_s": 4.0, "seed": 3, **kw})
    imu = dataclasses.replace(
        cfg.imu,
        gyro_noise_sd_rad_s=0.0,
        accel_noise_sd_m_s2=0.0,
        gyro_bias_sd_rad_s=0.0,
        accel_bias_sd_m_s2=0.0,
        orientation_noise_deg=0.0,
        inclination_bias_deg=0.0,
    )
    return cfg.replace(imu=imu)
