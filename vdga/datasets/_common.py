"""Where the shared real data lives, and the one error its loaders raise."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from vdga._errors import VdgaError

__all__ = ["SOURCES", "DatasetError", "shared_data_dir", "source_dir"]

#: The shared sources (folder names under the data root), in REAL.md's order.
SOURCES = (
    "slambook2_rgbd",
    "tum_depth",
    "bouguet_left",
    "reklab_ankle",
    "gatk_gait",
    "ipol_gait",
    "alzuhiri_camimu",
)

#: Environment variable that overrides the data root.
ENV_VAR = "VDGA_SHARED_DATA"


class DatasetError(VdgaError):
    """A file of a shared data set is missing or not what its README describes.

    Parameters
    ----------
    path : str or Path
        The file (or folder) concerned.
    message : str
        What is wrong and what was expected.
    """

    def __init__(self, path: object, message: str) -> None:
        self.path = str(path)
        self.reason = message
        super().__init__(f"{self.path}: {message}")


def shared_data_dir(root: str | Path | None = None) -> Path:
    """The folder holding the shared sources (one subfolder per source).

    ``root`` when given, else ``$VDGA_SHARED_DATA``, else ``../shared/data`` beside the
    repository (the checkout's parent), where the project keeps them. The folder may not
    exist: :func:`source_dir` says so when a source is asked for.
    """
    if root is not None:
        return Path(root)
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env)
    return Path(__file__).resolve().parents[2].parent / "shared" / "data"


def source_dir(name: str, root: str | Path | None = None) -> Path:
    """The folder of one source; raises :class:`DatasetError` when it is absent.

    ``root`` may be the data root or the source folder itself (its name is ``name``).
    """
    if name not in SOURCES:
        raise DatasetError(name, f"unknown source; expected one of {', '.join(SOURCES)}")
    base = shared_data_dir(root)
    folder = base if base.name == name and base.is_dir() else base / name
    if not folder.is_dir():
        raise DatasetError(folder, f"source {name} not found (set {ENV_VAR} or pass root)")
    return folder


def need_file(folder: Path, name: str) -> Path:
    """``folder / name``, which must be a file."""
    path = folder / name
    if not path.is_file():
        raise DatasetError(path, "missing file of the data set")
    return path


def check_shape(path: Path, what: str, a: np.ndarray, shape: tuple) -> np.ndarray:
    """``a`` must have ``shape`` (``None`` entries match any length)."""
    ok = a.ndim == len(shape) and all(
        s is None or s == n for s, n in zip(shape, a.shape, strict=False)
    )
    if not ok:
        want = "x".join("N" if s is None else str(s) for s in shape)
        raise DatasetError(path, f"{what}: expected shape {want}, got {a.shape}")
    return a


def check_finite(path: Path, what: str, a: np.ndarray) -> np.ndarray:
    if not np.isfinite(a).all():
        raise DatasetError(path, f"{what}: {int((~np.isfinite(a)).sum())} non-finite values")
    return a


def loadtxt(path: Path, what: str, **kw) -> np.ndarray:
    """``np.loadtxt`` with a one-line :class:`DatasetError` on unparsable text."""
    try:
        return np.loadtxt(path, ndmin=2, **kw)
    except ValueError as exc:
        raise DatasetError(path, f"{what}: not a numeric table ({exc})") from None


def loadmat(path: Path, *names: str) -> dict:
    """``scipy.io.loadmat`` (plain MAT v5 variables; no pickle, no code) of ``names``."""
    from scipy.io import loadmat as _loadmat

    try:
        d = _loadmat(path, variable_names=list(names))
    except (ValueError, TypeError, OSError, NotImplementedError) as exc:
        raise DatasetError(path, f"not a readable MAT file ({exc})") from None
    missing = [n for n in names if n not in d]
    if missing:
        raise DatasetError(path, f"missing MAT variable(s) {', '.join(missing)}")
    return {n: d[n] for n in names}


def imread(path: Path, flags: int, what: str) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), flags)
    if img is None:
        raise DatasetError(path, f"{what}: OpenCV cannot decode the image")
    return img
