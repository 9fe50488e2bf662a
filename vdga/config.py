"""One typed configuration for vdga, composed of each area's own config dataclass.

Each area keeps its settings as a frozen dataclass in its own package, with the
dissertation's values as documented defaults (``vdga.ground.GroundConfig``,
``vdga.gait.GaitConfig``, ...). :class:`VdgaConfig` composes them into one object that is
loaded from YAML, and dumped as ``config.yaml`` into every output folder so that a result says
how it was made.

Loading is strict: an unknown section or key, or a value of the wrong type, is a
:class:`vdga.ConfigError` that names the file and the key. Values are never rewritten: an int
is accepted where a float is expected (YAML writes ``1`` for ``1.0``), nothing else is coerced.
A YAML file only needs the keys it changes; the rest keep their defaults.

Example
-------
``study.yaml``::

    ground:
      voxel_m: 0.02
    pipeline:
      train_fraction: 0.5

>>> cfg = load_config("study.yaml")          # doctest: +SKIP
>>> cfg.ground.voxel_m                        # doctest: +SKIP
0.02
"""

from __future__ import annotations

import dataclasses
import enum
import hashlib
import json
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from vdga._errors import ConfigError, VdgaError, yaml_problem
from vdga.conventions import MAX_ACCEL_BIAS_M_S2
from vdga.records import TopicMap

__all__ = [
    "PipelineConfig",
    "VdgaConfig",
    "config_from_dict",
    "config_hash",
    "config_to_dict",
    "dump_config",
    "load_config",
]


def _ground_config():
    from vdga.ground import GroundConfig

    return GroundConfig()


def _gait_config():
    from vdga.gait import GaitConfig

    return GaitConfig()


def _calib_config():
    from vdga.calib import CalibrationConfig

    return CalibrationConfig()


def _odometry_config():
    from vdga.odometry import OdometryConfig

    return OdometryConfig()


@dataclass(frozen=True)
class PipelineConfig:
    """How ``vdga process`` runs (what is computed comes from the other sections).

    Attributes
    ----------
    train_fraction : float
        Without ``--gait-model`` but with an FSR, a phase model is trained on this leading
        share of the walk's labelled IMU samples and evaluated on the rest (the honest
        protocol within one walk: contiguous blocks, never a random sample split).
    train_gap_s : float
        Seconds left out between the training block and the test block, so that no stride
        sits in both.
    min_train_strides : int
        Fewer labelled strides than this in the training block: no self-trained model.
    figures : bool
        Write ``figures/*.png`` (the dissertation's Figures 26-29 for this recording).
    rrd : bool
        Write ``recording.rrd`` (``--no-rrd`` turns it off).
    viz_frame_rate_hz : float
        The 3-D views of ``recording.rrd`` (camera pose, plane patch, depth image, cloud) are
        logged at most this often, in sensor time; 0 logs every frame. The time series
        (IMU, FSR, phase, inclination, height) are always complete. Every Rerun log costs
        0.3-1.7 ms here and a 224x171 depth image is 150 kB, so logging all 45 frames/s would
        cost more than the ground estimate and write 4 GB per 10 minutes.
    tilt_correction : {"none", "centred", "causal"}
        Remove the IMU fusion's slowly varying tilt (inclination) bias from the world normals
        with :class:`vdga.geometry.TiltBiasCorrector`, fitted on the recording's IMU series:
        ``centred`` (the whole walk, offline), ``causal`` (trailing windows, what a live
        system could do) or ``none`` (the dissertation's raw world frame, whose ~3 deg bias
        is what its Table 4 shows). Default ``centred``: it cuts the world-normal error 4-6x
        on simulated walks (docs/ground.md) and recordings are processed offline.
    orientation_smoothing : bool
        With ``tilt_correction: centred``, also smooth the tilt-corrected orientation with
        :class:`vdga.geometry.GyroOrientationSmoother` (centred 20 s window, constant gyro
        bias fitted): on simulated walks it brings the world-normal p95 from 1.6-2.3 deg to
        0.65-1.3 deg. It assumes a gyro bias that is constant over the recording.
    accel_bias_m_s2 : tuple of 3 floats or None
        The IMU's accelerometer bias in S, m/s^2, when known (``vdga process --accel-bias
        FILE`` reads it from ``vdga calibrate-accel``'s file). The tilt correction then holds
        it fixed instead of estimating it from the walk: on a straight walk a walk cannot tell
        the bias from a tilt of the floor, which leaves about |b| / g of world-frame error
        (docs/ground.md). None: estimated from the walk (turns make it observable).
    truth_metrics : bool
        When the recording carries the simulator's ``/truth/...`` topics, compare the ground
        plane, the heel strikes and the phase labels with them (summary.json ``vs_truth``).
        Reading the truth is an extra pass over the recording.
    phase_bins : int
        Bins of the gait cycle in the across-the-cycle figures (Figures 26-28).
    gap_factor : float
        An interval between consecutive messages of a stream longer than ``gap_factor``
        times the stream's median interval counts as a gap in ``summary.json``.
    progress_every_s : float
        Seconds between progress reports (the terminal's progress bar).
    segment_s : float
        After the depth pass, the whole-walk stages (tilt correction, gait, metrics) work on
        consecutive time segments of at most about this length, seconds, reading the pass's
        series back from files, so that memory does not grow with the recording
        (docs/pipeline.md "Memory"). A recording up to this long is one segment (every
        stage sees the whole walk). On a longer one the tilt fit and the smoother run per
        segment (each with its own accelerometer-bias estimate), and the self-trained phase
        model trains on the first segment and is tested on the rest of the walk.
    segment_margin_s : float
        Seconds of data read on either side of a segment, so that the filters (which reach
        ~20 s) and the gait features see the same samples as on the whole walk.
    """

    train_fraction: float = 0.6
    train_gap_s: float = 2.0
    min_train_strides: int = 5
    figures: bool = True
    rrd: bool = True
    viz_frame_rate_hz: float = 5.0
    tilt_correction: str = "centred"
    orientation_smoothing: bool = True
    accel_bias_m_s2: tuple[float, float, float] | None = None
    truth_metrics: bool = True
    phase_bins: int = 50
    gap_factor: float = 2.0
    progress_every_s: float = 0.2
    segment_s: float = 900.0
    segment_margin_s: float = 60.0

    def __post_init__(self) -> None:
        if not 0.0 < self.train_fraction < 1.0:
            raise ConfigError(f"train_fraction must lie in (0, 1), got {self.train_fraction}")
        if self.train_gap_s < 0:
            raise ConfigError(f"train_gap_s must be >= 0 seconds, got {self.train_gap_s}")
        if self.min_train_strides < 1:
            raise ConfigError(f"min_train_strides must be >= 1, got {self.min_train_strides}")
        if not self.viz_frame_rate_hz >= 0:
            raise ConfigError(f"viz_frame_rate_hz must be >= 0, got {self.viz_frame_rate_hz}")
        if self.phase_bins < 4:
            raise ConfigError(f"phase_bins must be >= 4, got {self.phase_bins}")
        if self.tilt_correction not in ("none", "centred", "causal"):
            raise ConfigError(
                f"tilt_correction must be 'none', 'centred' or 'causal', got {self.tilt_correction!r}"
            )
        if self.accel_bias_m_s2 is not None:
            b = self.accel_bias_m_s2
            if len(b) != 3 or not all(abs(float(v)) <= MAX_ACCEL_BIAS_M_S2 for v in b):
                raise ConfigError(
                    f"accel_bias_m_s2 must be 3 numbers in m/s^2 (|b| <= {MAX_ACCEL_BIAS_M_S2:g}), got {b!r}"
                )
        if not self.gap_factor > 1.0:
            raise ConfigError(f"gap_factor must be > 1, got {self.gap_factor}")
        if not self.segment_s >= 10.0:
            raise ConfigError(f"segment_s must be >= 10 seconds, got {self.segment_s}")
        if not 0.0 <= self.segment_margin_s <= self.segment_s / 2:
            # A segment is at least half of segment_s long: a longer margin would reach past
            # its neighbour into a segment whose normals are already corrected.
            raise ConfigError(
                f"segment_margin_s must lie in [0, segment_s / 2], got {self.segment_margin_s}"
            )
        if not self.progress_every_s > 0:
            raise ConfigError(f"progress_every_s must be > 0, got {self.progress_every_s}")


def _pipeline_config():
    return PipelineConfig()


@dataclass(frozen=True)
class VdgaConfig:
    """Every setting of a processing run, one section per area.

    Attributes
    ----------
    topics : TopicMap
        Topic name of each stream (``depth``, ``cam_info``, ``intensity``, ``imu``,
        ``heel_pressure``); ``vdga process --topic kind=/name`` overrides single entries.
    ground : vdga.ground.GroundConfig
        Ground-plane estimation (crop, voxel, normals, RANSAC, gravity prior).
    gait : vdga.gait.GaitConfig
        Heel-strike detection and phase labels (FSR threshold, hysteresis, refractory period,
        plausible stride lengths).
    calib : vdga.calib.CalibrationConfig
        Camera-IMU calibration (``vdga calibrate``); not used by ``vdga process``, kept here so
        that one file configures every command.
    odometry : vdga.odometry.OdometryConfig
        Depth odometry and the ground map (``vdga map``); not used by ``vdga process``.
    pipeline : PipelineConfig
        The processing run itself (defined here, not in vdga.pipeline, so that the
        configuration does not import the orchestration) (self-trained model split, figures, Rerun decimation).
    """

    topics: TopicMap = field(default_factory=TopicMap)
    ground: Any = field(default_factory=_ground_config)
    gait: Any = field(default_factory=_gait_config)
    calib: Any = field(default_factory=_calib_config)
    odometry: Any = field(default_factory=_odometry_config)
    pipeline: Any = field(default_factory=_pipeline_config)

    def replace(self, **sections: Any) -> VdgaConfig:
        """A copy with whole sections replaced (``cfg.replace(gait=...)``)."""
        return dataclasses.replace(self, **sections)


def _section_classes() -> dict[str, type]:
    """The dataclass of each section (from the defaults, so areas own their classes)."""
    default = VdgaConfig()
    return {f.name: type(getattr(default, f.name)) for f in dataclasses.fields(VdgaConfig)}


# --------------------------------------------------------------------------------------
# dict -> dataclass, strictly


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


def _convert(value: Any, tp: Any, where: str, default: Any) -> Any:
    """Check ``value`` (from YAML) against annotation ``tp``; return it in the field's type.

    Only lossless conversions: int -> float, list -> tuple, str -> Enum member by value.
    """
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin is typing.Union or (types.UnionType is not None and origin is types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, where, default)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(errors[-1] if errors else f"{where}: no type accepts {value!r}")
    if origin is typing.Literal:
        if value in args and type(value) in {type(a) for a in args}:
            return value
        raise ConfigError(f"{where}: expected one of {list(args)}, got {value!r}")
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise ConfigError(f"{where}: expected true or false, got {value!r}")
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise ConfigError(f"{where}: expected an integer, got {value!r}")
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise ConfigError(f"{where}: expected a number, got {value!r}")
    if tp is str:
        if isinstance(value, str):
            return value
        raise ConfigError(f"{where}: expected a string, got {value!r}")
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        if origin is tuple and len(args) == 2 and args[1] is Ellipsis:
            items = [_convert(v, args[0], f"{where}[{i}]", None) for i, v in enumerate(value)]
        elif origin is tuple and args:
            if len(value) != len(args):
                raise ConfigError(f"{where}: expected {len(args)} values, got {len(value)}")
            items = [
                _convert(v, a, f"{where}[{i}]", None)
                for i, (v, a) in enumerate(zip(value, args, strict=False))
            ]
        else:
            inner = args[0] if args else Any
            items = [_convert(v, inner, f"{where}[{i}]", None) for i, v in enumerate(value)]
        return tuple(items) if origin is tuple else items
    if origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {value!r}")
        kt, vt = args if args else (Any, Any)
        return {
            _convert(k, kt, f"{where}", None): _convert(v, vt, f"{where}.{k}", None)
            for k, v in value.items()
        }
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        try:
            return tp(value)
        except ValueError:
            raise ConfigError(
                f"{where}: expected one of {[m.value for m in tp]}, got {value!r}"
            ) from None
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return _build(tp, value, where, default)
    # An annotation this loader does not know: accept only the default's own type.
    if default is not None and isinstance(value, type(default)):
        return value
    raise ConfigError(f"{where}: cannot check a value of type {_type_name(tp)}; got {value!r}")


def _build(cls: type, data: Any, where: str, default: Any = None) -> Any:
    """Instantiate dataclass ``cls`` from mapping ``data``, starting from ``default``."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{where}: expected a mapping of settings, got {data!r}")
    base = default if default is not None else cls()
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(map(str, data)) - names)
    if unknown:
        raise ConfigError(
            f"{where}: unknown key {unknown[0]!r}"
            + (f" (and {len(unknown) - 1} more)" if len(unknown) > 1 else "")
            + f"; known keys: {sorted(names)}"
        )
    values = {}
    for key, value in data.items():
        values[key] = _convert(value, hints.get(key, Any), f"{where}.{key}", getattr(base, key))
    try:
        return dataclasses.replace(base, **values)
    except (VdgaError, ValueError, TypeError) as exc:
        raise ConfigError(f"{where}: {exc}") from exc


def config_from_dict(data: dict | None, *, source: str = "<config>") -> VdgaConfig:
    """A :class:`VdgaConfig` from a nested mapping (sections of keys); missing keys keep defaults.

    Raises
    ------
    ConfigError
        On an unknown section or key, or a value of the wrong type; the message starts with
        ``source`` and names the key (``study.yaml: ground.voxel_mm: unknown key ...``).
    """
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: expected a mapping of sections at the top level")
    classes = _section_classes()
    unknown = sorted(set(map(str, data)) - set(classes))
    if unknown:
        raise ConfigError(
            f"{source}: unknown section {unknown[0]!r}; known sections: {sorted(classes)}"
        )
    default = VdgaConfig()
    sections = {}
    for name, section in data.items():
        try:
            sections[name] = _build(classes[name], section, name, getattr(default, name))
        except ConfigError as exc:
            raise ConfigError(f"{source}: {exc}") from None
    return default.replace(**sections)


def load_config(path: str | Path | None) -> VdgaConfig:
    """Load a YAML configuration file (``None``: all defaults). See :func:`config_from_dict`."""
    if path is None:
        return VdgaConfig()
    import yaml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read the configuration file ({exc.strerror})") from None
    try:
        data = yaml.safe_load(text)
    except (yaml.YAMLError, RecursionError) as exc:
        raise ConfigError(f"{path}: not valid YAML ({yaml_problem(exc)})") from None
    return config_from_dict(data, source=str(path))


# --------------------------------------------------------------------------------------
# dataclass -> plain data


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value) if f.init}
    if isinstance(value, enum.Enum):
        return _plain(value.value)
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if hasattr(value, "tolist"):  # numpy scalars and arrays
        return value.tolist()
    return value


def config_to_dict(config: VdgaConfig) -> dict:
    """The whole configuration as plain nested dicts/lists/scalars (YAML/JSON-ready)."""
    return _plain(config)


def dump_config(config: VdgaConfig, path: str | Path) -> Path:
    """Write ``config`` as YAML (every key, defaults included) to ``path``; returns the path."""
    import yaml

    path = Path(path)
    header = "# vdga configuration of this run (load with `vdga process --config`)\n"
    path.write_text(
        header + yaml.safe_dump(config_to_dict(config), sort_keys=False), encoding="utf-8"
    )
    return path


def config_hash(config: VdgaConfig) -> str:
    """SHA-256 (hex) of the canonical JSON of the configuration; equal configs, equal hashes."""
    blob = json.dumps(config_to_dict(config), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()
