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
from vdga.records import TopicMap

__all__ = [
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


def _pipeline_config():
    from vdga.pipeline._config import PipelineConfig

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
    pipeline : vdga.pipeline.PipelineConfig
        The processing run itself (self-trained model split, figures, Rerun decimation).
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
