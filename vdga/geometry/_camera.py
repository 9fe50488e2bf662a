"""Pinhole camera model with plumb_bob / radtan distortion."""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from vdga._errors import InputError

__all__ = ["PinholeCamera"]


@dataclass(frozen=True)
class PinholeCamera:
    """A pinhole camera with radial-tangential (plumb_bob) distortion, frame C (optical).

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fx, fy, cx, cy : float
        Focal lengths and principal point in pixels.
    dist : tuple of float
        OpenCV/plumb_bob coefficients ``(k1, k2, p1, p2[, k3])``; Kalibr's radtan is the
        first four.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    dist: tuple[float, ...] = field(default=(0.0, 0.0, 0.0, 0.0, 0.0))

    def __post_init__(self) -> None:
        vals = (self.fx, self.fy, self.cx, self.cy, *self.dist)
        if self.width <= 0 or self.height <= 0:
            raise InputError(f"camera size must be positive, got {self.width}x{self.height}")
        if not all(np.isfinite(v) for v in vals) or self.fx <= 0 or self.fy <= 0:
            raise InputError(f"camera intrinsics must be finite with fx, fy > 0, got {vals}")

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float, vfov_deg: float) -> PinholeCamera:
        """An undistorted camera of the given size and horizontal/vertical field of view."""
        fx = (width / 2.0) / np.tan(np.radians(hfov_deg) / 2.0)
        fy = (height / 2.0) / np.tan(np.radians(vfov_deg) / 2.0)
        return cls(width, height, fx, fy, (width - 1) / 2.0, (height - 1) / 2.0)

    @classmethod
    def from_K(cls, width: int, height: int, K: np.ndarray, dist=()) -> PinholeCamera:
        """From a 3x3 intrinsic matrix and distortion coefficients."""
        K = np.asarray(K, dtype=float).reshape(3, 3)
        d = tuple(float(x) for x in dist) or (0.0, 0.0, 0.0, 0.0, 0.0)
        return cls(int(width), int(height), K[0, 0], K[1, 1], K[0, 2], K[1, 2], d)

    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix, shape (3, 3)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def dist_array(self) -> np.ndarray:
        """Distortion coefficients as a float64 array of length 5 (k1, k2, p1, p2, k3)."""
        d = np.zeros(5)
        d[: len(self.dist)] = self.dist
        return d

    @property
    def is_distorted(self) -> bool:
        return bool(np.any(np.asarray(self.dist) != 0.0))

    @cached_property
    def rays(self) -> np.ndarray:
        """Per-pixel ray directions with z = 1, shape (height, width, 3), float32, frame C.

        A point at z-depth ``d`` of pixel (v, u) is ``d * rays[v, u]``. Distortion is removed
        once here (OpenCV ``undistortPoints``) so that back-projection is one multiply.
        """
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64),
                           np.arange(self.height, dtype=np.float64))
        if self.is_distorted:
            import cv2

            pts = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
            und = cv2.undistortPoints(pts, self.K, self.dist_array).reshape(self.height, self.width, 2)
            x, y = und[..., 0], und[..., 1]
        else:
            x = (u - self.cx) / self.fx
            y = (v - self.cy) / self.fy
        rays = np.stack([x, y, np.ones_like(x)], axis=-1).astype(np.float32)
        rays.setflags(write=False)
        return rays

    def project(self, points_c: np.ndarray) -> np.ndarray:
        """Project points in frame C, shape (N, 3) in metres, to pixels (N, 2), with distortion."""
        p = np.asarray(points_c, dtype=np.float64).reshape(-1, 3)
        x = p[:, 0] / p[:, 2]
        y = p[:, 1] / p[:, 2]
        k1, k2, p1, p2, k3 = self.dist_array
        r2 = x * x + y * y
        radial = 1 + k1 * r2 + k2 * r2**2 + k3 * r2**3
        xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
        yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
        return np.stack([self.fx * xd + self.cx, self.fy * yd + self.cy], axis=1)

    def backproject(self, depth_m: np.ndarray) -> np.ndarray:
        """Depth image (H, W) of z-depth in metres to points (H, W, 3) in frame C (NaN kept)."""
        depth_m = np.asarray(depth_m)
        if depth_m.shape != (self.height, self.width):
            raise InputError(
                f"depth image is {depth_m.shape[1] if depth_m.ndim > 1 else '?'}x{depth_m.shape[0]}, "
                f"camera is {self.width}x{self.height}"
            )
        return self.rays * depth_m[..., None].astype(np.float32, copy=False)
