"""Kalibr file formats: ``camchain-imucam.yaml`` (mount calibration) and checkerboard targets.

Read with ``yaml.safe_load`` only. Reading accepts every key Kalibr writes (``cam_overlaps``,
``T_cn_cnm1``, further cameras ``cam1...``) and ignores those vdga does not use; writing emits
exactly the keys Kalibr's own parsers read, so files go both ways unchanged.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from vdga._errors import ConfigError, InputError, yaml_problem
from vdga.geometry import CheckerboardTarget, MountCalibration, PinholeCamera

__all__ = ["read_camchain", "read_mount", "read_target", "write_mount", "write_target"]


def _load(path: Path, what: str) -> dict[str, Any]:
    import yaml

    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: {what} file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read {what} file ({exc})") from None
    try:
        data = yaml.safe_load(text)
    except (yaml.YAMLError, RecursionError) as exc:
        raise ConfigError(f"{path}: not valid YAML: {yaml_problem(exc)}") from None
    if not isinstance(data, dict):
        article = "an" if what[:1].lower() in "aeiou" else "a"
        raise ConfigError(
            f"{path}: {article} {what} file must be a YAML mapping, got {type(data).__name__}"
        )
    return data


def _numbers(path: Path, key: str, value: Any, n: int | None = None) -> list[float]:
    if not isinstance(value, list | tuple) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in value
    ):
        raise ConfigError(f"{path}: key {key!r} must be a list of numbers, got {value!r}")
    if n is not None and len(value) != n:
        raise ConfigError(f"{path}: key {key!r} must have {n} numbers, got {len(value)}")
    out = [float(v) for v in value]
    if not all(math.isfinite(v) for v in out):
        raise ConfigError(f"{path}: key {key!r} holds non-finite numbers: {value!r}")
    return out


def read_mount(path: str | Path, camera: str | None = None) -> MountCalibration:
    """Read a mount calibration from a Kalibr ``camchain-imucam.yaml``.

    Parameters
    ----------
    path : str or Path
        The YAML file (as written by Kalibr's ``kalibr_calibrate_imu_camera`` or vdga).
    camera : str, optional
        Which camera block to use (``"cam0"``, ``"cam1"``...); default ``cam0``, or the only
        ``camN`` block when there is just one.

    Returns
    -------
    MountCalibration
        ``T_cam_imu`` (4, 4) maps IMU-frame points into the camera frame;
        ``timeshift_cam_imu_s`` in seconds (t_imu = t_cam + shift); ``camera`` intrinsics
        (pinhole, radtan) when ``intrinsics`` and ``resolution`` are given; ``rostopic``.

    Raises
    ------
    ConfigError
        Naming the file and key: missing file or key, a camera model or distortion model vdga
        does not handle (only pinhole + radtan/none), malformed numbers, or a ``T_cam_imu``
        that is not a rigid transform.
    """
    path = Path(path)
    block, where = _camera_block(path, camera, "mount calibration")

    if "T_cam_imu" not in block:
        raise ConfigError(
            f"{path}: key {where}T_cam_imu missing (a camchain.yaml without IMU is not a mount "
            "calibration; use Kalibr's camchain-imucam.yaml)"
        )
    rows = block["T_cam_imu"]
    if not isinstance(rows, list) or len(rows) != 4:
        raise ConfigError(f"{path}: key {where}T_cam_imu must be a 4x4 list of rows")
    T = np.array([_numbers(path, f"{where}T_cam_imu", r, 4) for r in rows])

    shift = block.get("timeshift_cam_imu", 0.0)
    if isinstance(shift, bool) or not isinstance(shift, int | float) or not math.isfinite(shift):
        raise ConfigError(
            f"{path}: key {where}timeshift_cam_imu must be a number of seconds, got {shift!r}"
        )
    cam = _intrinsics(path, block, where)
    topic = _rostopic(path, block, where)
    try:
        return MountCalibration(T, float(shift), cam, topic)
    except InputError as exc:
        raise ConfigError(f"{path}: key {where}T_cam_imu: {exc}") from None


def read_camchain(
    path: str | Path, camera: str | None = None
) -> tuple[PinholeCamera, MountCalibration | None, str]:
    """Intrinsics from a Kalibr ``camchain.yaml`` (with or without the IMU).

    Kalibr's camera step writes ``camchain.yaml`` with intrinsics only (the ``--cams``
    input of its camera-IMU step); its camera-IMU step adds ``T_cam_imu``. Both are what a
    user has before ``vdga calibrate``.

    Parameters
    ----------
    path : str or Path
        The YAML file.
    camera : str, optional
        The camera block, as in :func:`read_mount`.

    Returns
    -------
    camera : PinholeCamera
        The intrinsics (pinhole, radtan).
    mount : MountCalibration or None
        The whole mount when the block has ``T_cam_imu`` (its lever arm a prior), else None.
    rostopic : str
        The camera's topic (``/depth`` when absent).

    Raises
    ------
    ConfigError
        Naming the file and key, as :func:`read_mount`; also when the block has no
        ``intrinsics``.
    """
    path = Path(path)
    block, where = _camera_block(path, camera, "camchain")
    mount = read_mount(path, camera) if "T_cam_imu" in block else None
    cam = mount.camera if mount is not None else _intrinsics(path, block, where)
    if cam is None:
        raise ConfigError(
            f"{path}: key {where}intrinsics missing: expected a Kalibr camchain.yaml with the "
            "camera's intrinsics and resolution"
        )
    return cam, mount, _rostopic(path, block, where)


def _camera_block(path: Path, camera: str | None, what: str) -> tuple[dict, str]:
    data = _load(path, what)
    cams = sorted(
        k for k in data if isinstance(k, str) and k.startswith("cam") and isinstance(data[k], dict)
    )
    if camera is None:
        camera = "cam0" if "cam0" in data or len(cams) != 1 else cams[0]
    block = data.get(camera)
    if not isinstance(block, dict):
        raise ConfigError(
            f"{path}: no camera block {camera!r}; found {cams or 'none'} (Kalibr camchain-imucam.yaml)"
        )
    return block, f"{camera}."


def _rostopic(path: Path, block: dict, where: str) -> str:
    topic = block.get("rostopic", "/depth")
    if not isinstance(topic, str):
        raise ConfigError(f"{path}: key {where}rostopic must be a topic name, got {topic!r}")
    return topic


def _intrinsics(path: Path, block: dict, where: str) -> PinholeCamera | None:
    """The block's pinhole camera, or None without ``intrinsics``."""
    cam = None
    model = block.get("camera_model", "pinhole")
    if model != "pinhole":
        raise ConfigError(
            f"{path}: key {where}camera_model is {model!r}; vdga handles 'pinhole' only"
        )
    if "intrinsics" in block:
        fu, fv, pu, pv = _numbers(path, f"{where}intrinsics", block["intrinsics"], 4)
        if "resolution" not in block:
            raise ConfigError(f"{path}: key {where}resolution missing (needed with intrinsics)")
        res = block["resolution"]
        if not (
            isinstance(res, list)
            and len(res) == 2
            and all(isinstance(v, int) and v > 0 for v in res)
        ):
            raise ConfigError(
                f"{path}: key {where}resolution must be [width, height] in pixels, got {res!r}"
            )
        dmodel = block.get("distortion_model", "radtan")
        if dmodel == "radtan":
            dist = tuple(
                _numbers(path, f"{where}distortion_coeffs", block.get("distortion_coeffs"), 4)
            )
        elif dmodel == "none":
            dist = (0.0, 0.0, 0.0, 0.0)
        else:
            raise ConfigError(
                f"{path}: key {where}distortion_model is {dmodel!r}; vdga handles 'radtan' (plumb_bob) and 'none'"
            )
        try:
            cam = PinholeCamera(res[0], res[1], fu, fv, pu, pv, dist)
        except InputError as exc:
            raise ConfigError(f"{path}: key {where}intrinsics: {exc}") from None
    return cam


def write_mount(path: str | Path, mount: MountCalibration, *, comment: str | None = None) -> None:
    """Write a mount calibration as a Kalibr ``camchain-imucam.yaml`` (block ``cam0``).

    Keys: ``camera_model: pinhole``, ``intrinsics [fu, fv, pu, pv]``,
    ``distortion_model: radtan``, ``distortion_coeffs [k1, k2, r1, r2]``, ``resolution``,
    ``T_cam_imu``, ``timeshift_cam_imu``, ``rostopic`` (intrinsics keys only when the mount
    has a camera). Floats are written in shortest round-trip form, so reading gives back the
    same numbers.

    Raises
    ------
    ConfigError
        If the camera has a non-zero k3 (Kalibr's radtan has four coefficients).
    """
    import yaml

    path = Path(path)
    block: dict[str, Any] = {}
    cam = mount.camera
    if cam is not None:
        d = [float(x) for x in cam.dist] + [0.0] * (4 - len(cam.dist))
        if len(d) > 4 and any(x != 0.0 for x in d[4:]):
            raise ConfigError(
                f"{path}: camera has k3 = {d[4]}; Kalibr's radtan model holds only k1, k2, r1, r2"
            )
        block.update(
            camera_model="pinhole",
            intrinsics=[float(cam.fx), float(cam.fy), float(cam.cx), float(cam.cy)],
            distortion_model="radtan",
            distortion_coeffs=d[:4],
            resolution=[int(cam.width), int(cam.height)],
        )
    block.update(
        T_cam_imu=[[float(v) for v in row] for row in np.asarray(mount.T_cam_imu)],
        timeshift_cam_imu=float(mount.timeshift_cam_imu_s),
        rostopic=str(mount.rostopic),
    )
    head = "# Kalibr camchain-imucam.yaml (T_cam_imu maps IMU-frame points into the camera frame;\n"
    head += "# t_imu = t_cam + timeshift_cam_imu, seconds). Written by vdga.\n"
    if comment:
        head += "".join(f"# {line}\n" for line in comment.splitlines())
    text = yaml.safe_dump({"cam0": block}, default_flow_style=None, sort_keys=False, width=200)
    path.write_text(head + text, encoding="utf-8")


def read_target(path: str | Path) -> CheckerboardTarget:
    """Read a Kalibr checkerboard target YAML (``targetCols``/``targetRows`` internal corners).

    Raises
    ------
    ConfigError
        Naming the file and key: missing file/key, ``target_type`` other than checkerboard,
        non-positive counts or spacings.
    """
    path = Path(path)
    data = _load(path, "target")
    ttype = data.get("target_type")
    if ttype != "checkerboard":
        raise ConfigError(
            f"{path}: key target_type is {ttype!r}; vdga handles Kalibr 'checkerboard' targets only"
        )
    vals: dict[str, Any] = {}
    for key in ("targetCols", "targetRows"):
        v = data.get(key)
        if isinstance(v, bool) or not isinstance(v, int):
            raise ConfigError(
                f"{path}: key {key} must be an integer count of internal corners, got {v!r}"
            )
        vals[key] = v
    for key in ("rowSpacingMeters", "colSpacingMeters"):
        v = data.get(key)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise ConfigError(f"{path}: key {key} must be a number of metres, got {v!r}")
        vals[key] = float(v)
    try:
        return CheckerboardTarget(
            cols=vals["targetCols"],
            rows=vals["targetRows"],
            col_spacing_m=vals["colSpacingMeters"],
            row_spacing_m=vals["rowSpacingMeters"],
        )
    except InputError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def write_target(path: str | Path, target: CheckerboardTarget) -> None:
    """Write a Kalibr checkerboard target YAML."""
    import yaml

    data = {
        "target_type": "checkerboard",
        "targetCols": int(target.cols),
        "targetRows": int(target.rows),
        "rowSpacingMeters": float(target.row_spacing_m),
        "colSpacingMeters": float(target.col_spacing_m),
    }
    head = "# Kalibr checkerboard target: targetCols/targetRows count internal corners. Written by vdga.\n"
    Path(path).write_text(head + yaml.safe_dump(data, sort_keys=False), encoding="utf-8")


def sidecar_mount_path(recording: str | Path) -> Path:
    """Where a recording's mount calibration sits: ``<stem>.mount.yaml`` beside it.

    ``<stem>`` is the file name without ``.bag`` / ``.mcap``, or a ROS2 bag folder's whole
    name. The simulator writes its true mount there and every command looks there when no
    ``--mount`` is given.
    """
    p = Path(recording)
    stem = p.stem if p.suffix in (".bag", ".mcap") else p.name
    return p.with_name(f"{stem}.mount.yaml")


def find_sidecar_mount(recording: str | Path) -> Path | None:
    """:func:`sidecar_mount_path` if that file exists, else None."""
    side = sidecar_mount_path(recording)
    return side if side.is_file() else None
