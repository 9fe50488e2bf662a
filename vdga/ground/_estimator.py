"""Ground-plane estimators: the family base and the normal-constrained RANSAC one."""

from __future__ import annotations

import math
from abc import abstractmethod

import numpy as np

from vdga._errors import InputError
from vdga.base import Estimator
from vdga.conventions import FrameStatus
from vdga.geometry import PinholeCamera
from vdga.ground._cloud import VoxelCloud, VoxelGrid, auto_stride, voxelize
from vdga.ground._config import GroundConfig
from vdga.ground._image import ImageGrid, PatchCloud, fit_patches, patches
from vdga.ground._plane import PlaneEstimate
from vdga.ground._ransac import fit_plane

__all__ = ["GroundEstimator", "NormalRansacGround"]

_DEFAULT_CONFIG = GroundConfig()


class GroundEstimator(Estimator):
    """Family base: ``estimate(depth_m, camera, gravity_c=None) -> self`` sets ``plane_``.

    Every ground estimator sets ``plane_`` (:class:`PlaneEstimate`), ``points_c_`` (N, 3) and
    ``inlier_mask_`` (N,), and never raises on bad frames: they give ``invalid_frame``.
    """

    @abstractmethod
    def estimate(self, depth_m, camera: PinholeCamera, gravity_c=None) -> GroundEstimator:
        """Estimate the ground plane of one depth frame."""


def _validate(depth, camera: PinholeCamera, config: GroundConfig):
    """Check a frame; return (array, metres per unit, None) or (None, None, reason)."""
    if not isinstance(depth, np.ndarray):
        try:
            depth = np.asarray(depth)
        except Exception as exc:  # any object: a frame never raises out of estimate()
            return None, None, f"not an array ({type(exc).__name__})"
    if depth.ndim != 2:
        return None, None, f"depth must be 2-D, got shape {depth.shape}"
    if depth.size > config.max_pixels:
        return None, None, f"{depth.size} pixels > max_pixels {config.max_pixels}"
    if depth.shape != (camera.height, camera.width):
        return (
            None,
            None,
            (
                f"depth is {depth.shape[1]}x{depth.shape[0]}, camera is {camera.width}x{camera.height}"
            ),
        )
    kind = depth.dtype.kind
    if kind == "f":
        scale = 1.0
    elif kind in "ui":
        scale = 1.0 / config.depth_units_per_m
    else:
        return None, None, f"depth dtype {depth.dtype} is neither float nor integer"
    return depth, scale, None


class NormalRansacGround(GroundEstimator):
    """Ground plane from one depth frame: crop, normals, normal-constrained RANSAC, refits.

    The dissertation's pipeline (7.2.1; PCL's SACSegmentationFromNormals with
    SACMODEL_NORMAL_PLANE as reference), on the organised depth image by default
    (``config.method="image"``: box-filtered window moments give every patch of the image
    its normal, no point cloud search) or on a voxel grid (``"voxel"``, the dissertation's
    preset): see ``docs/ground.md``.

    Parameters
    ----------
    config : GroundConfig or None
        All thresholds and sizes (None: the defaults).
    random_state : int, numpy.random.Generator or None
        Seed of the hypothesis sampling. The generator is created at the first ``estimate``
        and then carried across frames (so a recording is reproducible end to end).

    Attributes
    ----------
    plane_ : PlaneEstimate
        The last frame's plane, frame C (status ``ok``, ``no_plane`` or ``invalid_frame``).
    points_c_ : ndarray, shape (M, 3), float64
        Points of the last frame inside the crop, frame C, metres: patch window means
        (``"image"``) or voxel centroids (``"voxel"``).
    normals_c_ : ndarray, shape (M, 3), float64
        Their unit normals (sign arbitrary; NaN where too few neighbours).
    inlier_mask_ : ndarray, shape (M,), bool
        Which of ``points_c_`` are inliers of ``plane_``.
    n_points_ : int
        Back-projected points inside the crop (after the pixel stride).
    stride_ : int
        Pixel stride used.

    Notes
    -----
    Stateful on purpose: with ``config.seed_previous`` the previous ``ok`` plane is added to
    the next frame's hypotheses. Call :meth:`reset` between recordings. Bad frames (all zero,
    all NaN, non-finite, wrong size, too large, not numeric) never raise: they give
    ``plane_.status == "invalid_frame"`` with the reason in ``plane_.reason``.
    """

    def __init__(self, *, config: GroundConfig | None = None, random_state=None) -> None:
        self.config = config
        self.random_state = random_state

    def reset(self) -> NormalRansacGround:
        """Forget the previous frame's plane (start of a new recording)."""
        self._prev = None
        return self

    def _grid(self, camera: PinholeCamera, config: GroundConfig) -> VoxelGrid | ImageGrid:
        last = self.__dict__.get("_last_grid")
        if last is not None and last[0] is camera and last[1] is config:
            return last[2]  # the same objects as last frame: no hashing of the config
        cache = self.__dict__.setdefault("_grids", {})
        key = (camera, config)
        grid = cache.get(key)
        if grid is None:
            if len(cache) > 8:
                cache.clear()
            kind = ImageGrid if config.method == "image" else VoxelGrid
            grid = cache[key] = kind(camera, config, auto_stride(camera, config))
        self._last_grid = (camera, config, grid)
        return grid

    def estimate(self, depth_m, camera: PinholeCamera, gravity_c=None) -> NormalRansacGround:
        """Estimate the ground plane of one depth frame.

        Parameters
        ----------
        depth_m : ndarray, shape (H, W)
            Z-depth, float32/float64 metres (NaN, 0 = invalid) or integer in units of
            ``1 / config.depth_units_per_m`` metres (16UC1 millimetres by default; 0 = invalid).
        camera : PinholeCamera
            Intrinsics of the frame (its cached rays remove distortion).
        gravity_c : ndarray, shape (3,), optional
            Direction of gravity (pointing down) in C, any length, e.g.
            ``R_WC.inv().apply([0, 0, -1])`` from the IMU orientation. Enables the gravity
            prior (planes far from horizontal are rejected).

        Returns
        -------
        self
        """
        config = self.config if self.config is not None else _DEFAULT_CONFIG
        if not isinstance(camera, PinholeCamera):
            raise InputError(f"camera must be a PinholeCamera, got {type(camera).__name__}")
        if "_rng" not in self.__dict__:
            self._rng = np.random.default_rng(self.random_state)
            self._prev = None
        rng = self._rng
        up_c = None
        if gravity_c is not None:
            g = np.asarray(gravity_c, dtype=np.float64).reshape(-1)
            gn = math.sqrt(float(g @ g)) if g.shape == (3,) else 0.0
            if not math.isfinite(gn) or gn == 0:
                raise InputError(f"gravity_c must be a finite nonzero 3-vector, got {gravity_c!r}")
            up_c = -g / gn
        grid = self._grid(camera, config)
        self.stride_ = grid.stride
        depth, scale, reason = _validate(depth_m, camera, config)
        if reason is None:
            s = grid.stride
            zs = depth[::s, ::s]
            valid = (
                np.count_nonzero(np.isfinite(zs) & (zs > 0))
                if scale == 1.0
                else np.count_nonzero(zs > 0)
            )
            frac = valid / zs.size
            if frac < config.min_valid_fraction:
                reason = f"{100 * frac:.2f}% valid pixels < {100 * config.min_valid_fraction:g}%"
        if reason is not None:
            self._set(PlaneEstimate.failed(FrameStatus.INVALID_FRAME, reason), None, None)
            return self
        prev = self._prev if config.seed_previous else None
        with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
            if config.method == "image":
                cloud = patches(depth, scale, grid, config)
                plane, mask = fit_patches(cloud, config, rng, up_c, prev)
            else:
                cloud = voxelize(depth, scale, grid, config)
                plane, mask = fit_plane(cloud, grid, config, rng, up_c, prev)
        self._set(plane, cloud, mask)
        if plane.ok:
            self._prev = (plane.normal_c, plane.height_m)
        return self

    def _set(self, plane: PlaneEstimate, cloud: VoxelCloud | PatchCloud | None, mask) -> None:
        self.plane_ = plane
        self.n_points_ = 0 if cloud is None else cloud.n_points
        # The per-point arrays are built on first access (the live viewer and the odometry
        # read them; the ground pass does not, and the image method's are compacted then).
        self._cloud, self._mask, self._arrays = cloud, mask, None

    def _points(self):
        if self._arrays is None:
            cloud, mask = self._cloud, self._mask
            if cloud is None:
                e = np.empty((0, 3))
                self._arrays = (e, e.copy(), np.zeros(0, dtype=bool))
            elif isinstance(cloud, PatchCloud):
                v = np.flatnonzero(cloud.valid)
                self._arrays = (cloud.P[:, v].T.copy(), cloud.N[:, v].T.copy(), mask[v])
            else:
                self._arrays = (cloud.centroids, cloud.normals, mask)
        return self._arrays

    @property
    def points_c_(self) -> np.ndarray:
        """(M, 3) points of the last frame inside the crop (voxel centroids or patch means)."""
        return self._points()[0]

    @property
    def normals_c_(self) -> np.ndarray:
        """(M, 3) their unit normals (NaN where none)."""
        return self._points()[1]

    @property
    def inlier_mask_(self) -> np.ndarray:
        """(M,) which of ``points_c_`` are inliers of ``plane_``."""
        return self._points()[2]
