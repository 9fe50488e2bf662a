"""Settings of the gait-phase area, with the dissertation's values as defaults."""

from __future__ import annotations

from dataclasses import dataclass

from vdga._errors import ConfigError

__all__ = ["GaitConfig", "parse_fsr_threshold"]

#: FSR divider voltage with the subject's weight on the heel (dissertation 7.4: ~3.2 V).
NOMINAL_LOADED_V = 3.2


def parse_fsr_threshold(value: object) -> float | str:
    """Validate an FSR threshold setting: positive volts, or the string ``"auto"``.

    Accepts numbers and strings (``"2.1"``, ``"auto"``) so that CLI and YAML values pass
    through unchanged; raises :class:`vdga.ConfigError` otherwise.
    """
    if isinstance(value, str):
        if value.strip().lower() == "auto":
            return "auto"
        try:
            value = float(value)
        except ValueError:
            raise ConfigError(
                f"FSR threshold must be volts (a positive number) or 'auto', got {value!r}"
            ) from None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"FSR threshold must be volts or 'auto', got {value!r}")
    value = float(value)
    if not value > 0 or value != value or value == float("inf"):
        raise ConfigError(f"FSR threshold must be a positive finite voltage, got {value!r}")
    return value


@dataclass(frozen=True)
class GaitConfig:
    """Gait-phase settings (composed into ``VdgaConfig``).

    Attributes
    ----------
    fsr_threshold : float or "auto"
        Heel-strike threshold on the FSR voltage, volts (dissertation 7.2.2: 2.1 V), or
        ``"auto"``: a fixed fraction (2.1 / 3.2) of the recording's own loaded level.
    fsr_hysteresis_v : float
        The voltage must fall this far below the threshold before another strike can fire.
    refractory_s : float
        Minimum time between two heel strikes, seconds (rejects the mid-stance drop to 0 V
        and the heel re-contact late in stance/swing).
    min_stride_s, max_stride_s : float
        Strides outside these bounds (seconds) are excluded from the phase labels.
    max_stride_ratio : float
        Strides longer than ``ratio`` x or shorter than 1/``ratio`` x the recording's median
        stride are excluded too (missed or spurious strikes, stops).
    features : str
        Feature set of the phase model (see :func:`vdga.gait.build_features`).
    """

    fsr_threshold: float | str = 2.1
    fsr_hysteresis_v: float = 0.3
    refractory_s: float = 0.4
    min_stride_s: float = 0.4
    max_stride_s: float = 2.5
    max_stride_ratio: float = 1.5
    features: str = "imu+ground"

    def __post_init__(self) -> None:
        object.__setattr__(self, "fsr_threshold", parse_fsr_threshold(self.fsr_threshold))
        for name in ("fsr_hysteresis_v", "refractory_s", "min_stride_s", "max_stride_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v >= 0):
                raise ConfigError(f"GaitConfig.{name} must be a non-negative number, got {v!r}")
        if self.max_stride_s <= self.min_stride_s:
            raise ConfigError("GaitConfig.max_stride_s must exceed min_stride_s")
        if not self.max_stride_ratio > 1:
            raise ConfigError("GaitConfig.max_stride_ratio must be > 1")
