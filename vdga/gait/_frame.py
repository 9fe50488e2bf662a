"""A per-walk, donning-invariant sensor frame from the walk's own running statistics.

The unit sits on the shank (or foot) at an unknown height, pitch, roll and yaw, so the
sensor axes S mean something else at every donning. Walking itself fixes a frame: the shank
rotates mostly about one axis (the medio-lateral one), the dominant eigenvector of the gyro's
second moment; its sign is the one that makes the rotation's third moment positive (the swing's
fast forward rotation against the stance's slow backward one); and the walk's mean specific
force is gravity (the mean acceleration of a walk is ~0), which, made orthogonal to the axis,
is the second direction. In that frame ("G": e1 = e2 x e3 forward-ish, e2 mean up, e3 the
rotation axis) the gyro, accel and up direction no longer depend on how the unit was put on.

The statistics are accumulated per block of samples (1 s) with exponential forgetting, and the
frame computed at the end of a block is used for the next block's samples: causal, and the
same numbers sample by sample (:class:`FrameState`) as over a whole walk
(:func:`frame_series`).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["FrameSettings", "FrameState", "frame_series"]


class FrameSettings:
    """Block length, forgetting and warm-up of the walk frame (plain numbers).

    Parameters
    ----------
    block_n : int
        Samples per block (the frame is recomputed at the end of each).
    forget : float
        Weight of the past statistics at each block end, in (0, 1] (1: plain sums).
    warmup_blocks : int
        Blocks before the first frame (the features are NaN until then).
    """

    __slots__ = ("block_n", "forget", "warmup_blocks")

    def __init__(self, block_n: int, forget: float, warmup_blocks: int) -> None:
        self.block_n = int(block_n)
        self.forget = float(forget)
        self.warmup_blocks = int(warmup_blocks)


def _block_stats(g: np.ndarray, a: np.ndarray, h: np.ndarray) -> tuple:
    # The one place block sums are computed (batch and online call it on the same rows, so
    # both give the same numbers to the last bit).
    fin = np.isfinite(h)
    return (
        g.T @ g,
        np.einsum("ni,nj,nk->ijk", g, g, g),
        a.sum(axis=0),
        float(g.shape[0]),
        float(h[fin].sum()) if fin.any() else 0.0,
        float(fin.sum()),
    )


class _Running:
    __slots__ = ("a", "g2", "g3", "h", "n", "nh")

    def __init__(self) -> None:
        self.g2 = np.zeros((3, 3))
        self.g3 = np.zeros((3, 3, 3))
        self.a = np.zeros(3)
        self.n = 0.0
        self.h = 0.0
        self.nh = 0.0

    def add(self, stats: tuple, forget: float) -> None:
        g2, g3, a, n, h, nh = stats
        self.g2 = forget * self.g2 + g2
        self.g3 = forget * self.g3 + g3
        self.a = forget * self.a + a
        self.n = forget * self.n + n
        self.h = forget * self.h + h
        self.nh = forget * self.nh + nh

    def frame(self) -> tuple[np.ndarray, float, float]:
        """R_GS (3, 3) (rows: the G axes in S), the sagittal RMS rate (rad/s) and the mean
        height (m, NaN without one)."""
        _, vecs = np.linalg.eigh(self.g2)
        v = vecs[:, 2]
        if np.einsum("ijk,i,j,k->", self.g3, v, v, v) < 0:
            v = -v
        m = self.a - (self.a @ v) * v
        m = m / np.linalg.norm(m)
        R = np.stack([np.cross(m, v), m, v])
        rms = math.sqrt(max(float(v @ self.g2 @ v) / self.n, 1e-12))
        h = self.h / self.nh if self.nh > 0 else math.nan
        return R, rms, h


def frame_series(
    gyro: np.ndarray, accel: np.ndarray, height: np.ndarray | None, settings: FrameSettings
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The walk frame at every sample (causal).

    Parameters
    ----------
    gyro, accel : ndarray, shape (N, 3)
        Angular velocity (rad/s) and specific force (m/s^2) in S.
    height : ndarray, shape (N,), optional
        Camera height held at IMU time (NaN: none yet), for its running mean.

    Returns
    -------
    R_GS : ndarray, shape (N, 3, 3)
        NaN before the first frame (``warmup_blocks`` blocks).
    rms_rad_s : ndarray, shape (N,)
        Running RMS of the rate about the rotation axis.
    height_mean_m : ndarray, shape (N,)
    """
    n = gyro.shape[0]
    B = settings.block_n
    h = np.full(n, np.nan) if height is None else height
    R = np.full((n, 3, 3), np.nan)
    rms = np.full(n, np.nan)
    hm = np.full(n, np.nan)
    run = _Running()
    for k, b0 in enumerate(range(0, n, B)):
        b1 = min(b0 + B, n)
        if b1 - b0 < B:
            break  # the last, incomplete block ends no frame
        run.add(_block_stats(gyro[b0:b1], accel[b0:b1], h[b0:b1]), settings.forget)
        if k + 1 >= settings.warmup_blocks and b1 < n:
            Rk, rk, hk = run.frame()
            e = min(b1 + B, n)
            R[b1:e] = Rk
            rms[b1:e] = rk
            hm[b1:e] = hk
    return R, rms, hm


class FrameState:
    """The same frame sample by sample: ``push`` each sample, read ``R_GS``, ``rms``,
    ``height_mean`` (None / NaN before the first frame)."""

    __slots__ = ("R_GS", "R_list", "_a", "_g", "_h", "_i", "_k", "_run", "height_mean", "rms",
                 "settings")  # fmt: skip

    def __init__(self, settings: FrameSettings) -> None:
        self.settings = settings
        B = settings.block_n
        self._g = np.zeros((B, 3))
        self._a = np.zeros((B, 3))
        self._h = np.zeros(B)
        self._i = 0
        self._k = 0
        self._run = _Running()
        self.R_GS: np.ndarray | None = None
        self.R_list: list | None = None  # R_GS as nested Python floats (the online path)
        self.rms = math.nan
        self.height_mean = math.nan

    def push(self, gyro: np.ndarray, accel: np.ndarray, height: float) -> None:
        """Add one sample (after it has been transformed with the current frame)."""
        i = self._i
        self._g[i] = gyro
        self._a[i] = accel
        self._h[i] = height
        self._i = i + 1
        if self._i == self.settings.block_n:
            self._run.add(_block_stats(self._g, self._a, self._h), self.settings.forget)
            self._i = 0
            self._k += 1
            if self._k >= self.settings.warmup_blocks:
                self.R_GS, self.rms, self.height_mean = self._run.frame()
                self.R_list = self.R_GS.tolist()


# Rotations written as the same elementwise products and sums in the batch and the online
# path (matmul/einsum kernels round differently): a tree model's comparisons then see the same
# numbers in both, to the last bit.


def rotate_rows(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R[n] @ v[n] for R (N, 3, 3), v (N, 3) -> (N, 3)."""
    return R[:, :, 0] * v[:, 0, None] + R[:, :, 1] * v[:, 1, None] + R[:, :, 2] * v[:, 2, None]


def rotate_one(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R @ v for R (3, 3), v (3,): the same numbers as :func:`rotate_rows`."""
    return R[:, 0] * v[0] + R[:, 1] * v[1] + R[:, 2] * v[2]


def world_in_sensor(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R_WS^T v for unit quaternions q (..., 4) xyzw and world vectors v (..., 3)."""
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    v0, v1, v2 = v[..., 0], v[..., 1], v[..., 2]
    # Columns of R_WS dotted with v.
    c0 = v0 * (1 - 2 * (y * y + z * z)) + v1 * (2 * (x * y + w * z)) + v2 * (2 * (x * z - w * y))
    c1 = v0 * (2 * (x * y - w * z)) + v1 * (1 - 2 * (x * x + z * z)) + v2 * (2 * (y * z + w * x))
    c2 = v0 * (2 * (x * z + w * y)) + v1 * (2 * (y * z - w * x)) + v2 * (1 - 2 * (x * x + y * y))
    return np.stack([c0, c1, c2], axis=-1)


def rotate_list(R: list, v: list) -> list:
    """R @ v on Python floats (R as nested lists): the same operations, in the same order, as
    :func:`rotate_rows` (IEEE doubles either way), ~10x cheaper than arrays for one sample."""
    v0, v1, v2 = v
    return [r[0] * v0 + r[1] * v1 + r[2] * v2 for r in R]


def world_in_sensor_list(q: list, v: list) -> list:
    """:func:`world_in_sensor` for one sample on Python floats (the same expressions)."""
    x, y, z, w = q
    v0, v1, v2 = v
    return [
        v0 * (1 - 2 * (y * y + z * z)) + v1 * (2 * (x * y + w * z)) + v2 * (2 * (x * z - w * y)),
        v0 * (2 * (x * y - w * z)) + v1 * (1 - 2 * (x * x + z * z)) + v2 * (2 * (y * z + w * x)),
        v0 * (2 * (x * z + w * y)) + v1 * (2 * (y * z - w * x)) + v2 * (1 - 2 * (x * x + y * y)),
    ]
