"""KISS-ICP frame-to-map odometry on ToF depth clouds, IMU-aided, with a ground map."""

from __future__ import annotations

import numpy as np

from vdga._errors import ConfigError, InputError
from vdga.base import Estimator
from vdga.geometry import PinholeCamera
from vdga.odometry._config import OdometryConfig
from vdga.odometry._refine import refine_point_to_plane

__all__ = ["KissIcpOdometry", "OdometryEstimator", "depth_to_points"]

_DEFAULT_CONFIG = OdometryConfig()


def depth_to_points(depth_m, camera: PinholeCamera, config: OdometryConfig) -> np.ndarray:
    """Back-project a depth image, keep the configured z range, subsample pixels.

    Parameters
    ----------
    depth_m : ndarray, shape (H, W)
        Z-depth in metres, frame C (NaN or 0 = invalid).
    camera : PinholeCamera
        Intrinsics; its cached undistorted rays give ``p = z * ray``.
    config : OdometryConfig
        ``min_range_m``, ``max_range_m``, ``pixel_stride``.

    Returns
    -------
    ndarray, shape (N, 3), float64
        Points in frame C, metres.
    """
    z = np.asarray(depth_m)
    if z.shape != (camera.height, camera.width):
        raise InputError(f"depth image is {z.shape}, the camera is {camera.height}x{camera.width}")
    if z.dtype.kind != "f":
        raise InputError(f"depth_m must be float metres, got dtype {z.dtype}")
    s = config.pixel_stride
    z = z[::s, ::s]
    rays = camera.rays[::s, ::s]
    with np.errstate(invalid="ignore"):
        ok = np.isfinite(z) & (z > max(config.min_range_m, 0.0)) & (z <= config.max_range_m)
    return (rays[ok] * z[ok, None]).astype(np.float64)


class OdometryEstimator(Estimator):
    """Family base of depth odometry: per-frame ``update`` and batch ``estimate``.

    Results: ``stamp_ns_`` (N,), ``T_world_cam_`` (N, 4, 4), ``ground_map_`` (M, 3).
    """

    def update(self, stamp_ns, depth_m, camera, R_world_cam_prior=None):
        raise NotImplementedError

    def estimate(self, stamp_ns, depth_m, camera, R_world_cam_prior=None):
        raise NotImplementedError


class KissIcpOdometry(OdometryEstimator):
    """Camera trajectory from depth frames by KISS-ICP, the IMU giving each frame's rotation guess.

    Each frame is back-projected (:func:`depth_to_points`), downsampled by KISS-ICP's voxel
    filter and registered point-to-point to KISS-ICP's local voxel-hash map (its
    ``Registration`` and ``VoxelHashMap``; Vizzo et al., RA-L 2023). The initial guess is
    KISS-ICP's constant-velocity model, except that its rotation is replaced by the IMU's
    ``R_WC = R_WS(t_cam + timeshift) R_SC`` when the caller passes one: a shank-worn camera
    turns by up to ~10 deg between 45 fps frames, more than ICP converges from on its own.
    The world frame W is the IMU's (ENU, gravity along -z) with its origin at the first
    frame's camera centre (without an IMU: the first camera frame). The ground map
    accumulates the ground inliers of :class:`vdga.ground.NormalRansacGround` in W.

    Parameters
    ----------
    config : OdometryConfig or None
        All settings (None: the defaults).
    ground_config : vdga.ground.GroundConfig or None
        Settings of the ground estimator that selects the ground-map points (None: its
        defaults).
    random_state : int or None
        Seed of the ground estimator's RANSAC (ICP itself is deterministic).

    Attributes
    ----------
    stamp_ns_ : ndarray, shape (N,), int64
        Stamps of the frames processed, nanoseconds.
    T_world_cam_ : ndarray, shape (N, 4, 4)
        Camera pose per frame, ``p_W = T_world_cam p_C``, metres.
    n_points_ : ndarray, shape (N,), int
        Points registered per frame (after downsampling); 0 = frame skipped (pose
        extrapolated).
    ground_ok_ : ndarray, shape (N,), bool
        Whether the frame's ground plane was found (and added to the map).
    ground_map_ : ndarray, shape (M, 3), float64
        Ground inliers of all frames in W, voxel-downsampled to ``ground_map_voxel_m``.
    pose_ : ndarray, shape (4, 4)
        ``T_world_cam`` of the latest frame (set by every :meth:`update`).

    Notes
    -----
    Stateful: :meth:`update` adds one frame and sets ``pose_`` (the latest ``T_world_cam``,
    (4, 4)); :meth:`finish` publishes the arrays above (``stamp_ns_`` ... ``ground_map_``);
    :meth:`estimate` resets, runs a batch and finishes.
    Depth alone does not constrain sliding along a flat floor: see ``docs/odometry.md`` for
    what is and is not observable from a shank-worn camera.
    """

    def __init__(self, *, config=None, ground_config=None, random_state=0) -> None:
        self.config = config
        self.ground_config = ground_config
        self.random_state = random_state

    # -- state ---------------------------------------------------------------------------
    def reset(self) -> KissIcpOdometry:
        """Forget all frames (start of a new recording)."""
        from kiss_icp.mapping import VoxelHashMap
        from kiss_icp.registration import Registration

        from vdga.ground import NormalRansacGround

        cfg = self._cfg
        if not isinstance(cfg, OdometryConfig):
            raise ConfigError(f"config must be an OdometryConfig, got {type(cfg).__name__}")
        self._map = VoxelHashMap(cfg.voxel_m, cfg.map_radius_m, cfg.max_points_per_voxel)
        self._reg = Registration(cfg.max_iterations, cfg.convergence, cfg.max_threads)
        self._ground = NormalRansacGround(config=self.ground_config, random_state=self.random_state)
        self._stamps: list[int] = []
        self._poses: list[np.ndarray] = []
        self._npts: list[int] = []
        self._gok: list[bool] = []
        self._gmap_chunks: list[np.ndarray] = []
        self._gmap_pending = 0
        self._gmap = np.empty((0, 3))
        self._delta = np.eye(4)
        self._publish()
        return self

    @property
    def _cfg(self) -> OdometryConfig:
        return self.config if self.config is not None else _DEFAULT_CONFIG

    def _publish(self) -> None:
        self.stamp_ns_ = np.asarray(self._stamps, dtype=np.int64)
        self.T_world_cam_ = np.asarray(self._poses, dtype=np.float64).reshape(-1, 4, 4)
        self.n_points_ = np.asarray(self._npts, dtype=int)
        self.ground_ok_ = np.asarray(self._gok, dtype=bool)
        self.ground_map_ = self._ground_map()

    def _ground_map(self) -> np.ndarray:
        if self._gmap_chunks:
            from kiss_icp.voxelization import voxel_down_sample

            pts = np.concatenate([self._gmap, *self._gmap_chunks])
            self._gmap = voxel_down_sample(pts, self._cfg.ground_map_voxel_m)
            self._gmap_chunks = []
            self._gmap_pending = 0
        return self._gmap

    # -- action --------------------------------------------------------------------------
    def update(self, stamp_ns, depth_m, camera, R_world_cam_prior=None) -> KissIcpOdometry:
        """Add one depth frame.

        Parameters
        ----------
        stamp_ns : int
            Camera stamp, nanoseconds (non-decreasing).
        depth_m : ndarray, shape (H, W), float
            Z-depth in metres, frame C (NaN or 0 = invalid).
        camera : PinholeCamera
            Intrinsics of the frame.
        R_world_cam_prior : ndarray, shape (3, 3), optional
            The camera's world orientation ``R_WC`` from the IMU and the mount (e.g.
            :func:`vdga.geometry.camera_orientation`); None or NaN: no prior for this frame.

        Returns
        -------
        self
        """
        from kiss_icp.voxelization import voxel_down_sample

        if not isinstance(camera, PinholeCamera):
            raise InputError(f"camera must be a PinholeCamera, got {type(camera).__name__}")
        if "_map" not in self.__dict__:
            self.reset()
        cfg = self._cfg
        stamp = int(stamp_ns)
        if self._stamps and stamp < self._stamps[-1]:
            raise InputError(f"stamps must not decrease: {stamp} after {self._stamps[-1]}")
        R_prior = None
        if R_world_cam_prior is not None:
            R_prior = np.asarray(R_world_cam_prior, dtype=np.float64)
            if R_prior.shape != (3, 3):
                raise InputError(f"R_world_cam_prior must be (3, 3), got {R_prior.shape}")
            if not np.all(np.isfinite(R_prior)):
                R_prior = None
        pts = depth_to_points(depth_m, camera, cfg)
        down = voxel_down_sample(pts, 0.5 * cfg.voxel_m) if len(pts) else pts
        src = voxel_down_sample(down, 1.5 * cfg.voxel_m) if len(down) else down

        if not self._poses:
            T = np.eye(4)
            if R_prior is not None:
                T[:3, :3] = R_prior
        else:
            last = self._poses[-1]
            delta = self._delta.copy()
            delta[:3, 3] *= cfg.velocity_damping
            guess = last @ delta
            if R_prior is not None and cfg.use_imu_rotation:
                guess[:3, :3] = R_prior
            if len(src) >= 10 and not self._map.empty():
                s = cfg.kernel_m
                T = np.array(self._reg.align_points_to_map(src, self._map, guess, 3 * s, s))
                if cfg.point_to_plane:
                    T = self._refine(down, T, R_prior, cfg)
                if R_prior is not None and cfg.fix_imu_rotation:
                    T[:3, :3] = R_prior
            else:
                T = guess
            self._delta = np.linalg.inv(last) @ T
        if len(down):
            self._map.update(down, T)
        self._stamps.append(stamp)
        self._poses.append(T)
        self._npts.append(len(src))

        g_ok = False
        if (len(self._stamps) - 1) % cfg.ground_every == 0:
            # Gravity (down) in C = R_CW (0, 0, -1) = -(third row of R_WC); only when W is
            # the IMU's (without a prior W is the first camera frame, not gravity-aligned).
            g_c = -T[2, :3] if R_prior is not None else None
            self._ground.estimate(depth_m, camera, gravity_c=g_c)
            if self._ground.plane_.ok:
                g_ok = True
                inl = self._ground.points_c_[self._ground.inlier_mask_]
                self._gmap_chunks.append(inl @ T[:3, :3].T + T[:3, 3])
                self._gmap_pending += len(inl)
                if self._gmap_pending > 200_000:
                    self._ground_map()  # bounded memory: fold the pending chunks in
        self._gok.append(g_ok)
        # O(1) per frame: the latest pose now, the arrays in finish() (rebuilding them here
        # would cost O(N) per frame on long recordings).
        self.pose_ = T
        return self

    def _refine(self, frame_c, T, R_prior, cfg: OdometryConfig) -> np.ndarray:
        """Point-to-plane refinement against the map near the camera (see ``_refine.py``)."""
        import open3d as o3d
        from kiss_icp.voxelization import voxel_down_sample

        pts = self._map.point_cloud()
        pts = pts[np.linalg.norm(pts - T[:3, 3], axis=1) < cfg.max_range_m + 3 * cfg.kernel_m]
        if len(pts) < cfg.normal_knn or len(frame_c) < cfg.normal_knn:
            return T
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(frame_c))
        pcd.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(cfg.normal_knn))
        return refine_point_to_plane(
            voxel_down_sample(pts, cfg.voxel_m), frame_c, np.asarray(pcd.normals), T,
            R_prior if cfg.use_imu_rotation else None,
            max_distance_m=cfg.kernel_m, point_sigma_m=cfg.point_sigma_m,
            rotation_sigma_rad=np.radians(cfg.imu_rotation_sigma_deg),
            iterations=cfg.refine_iterations,
        )  # fmt: skip

    def finish(self) -> KissIcpOdometry:
        """Fold the pending ground points into ``ground_map_`` (call after the last update)."""
        if "_map" not in self.__dict__:
            self.reset()
        self._publish()
        return self

    def estimate(self, stamp_ns, depth_m, camera, R_world_cam_prior=None) -> KissIcpOdometry:
        """Reset and run a batch of frames.

        Parameters
        ----------
        stamp_ns : ndarray, shape (N,), int64
            Camera stamps, nanoseconds, non-decreasing.
        depth_m : sequence of N ndarrays of shape (H, W), or ndarray (N, H, W)
            Z-depth images in metres, frame C.
        camera : PinholeCamera
            Intrinsics.
        R_world_cam_prior : ndarray, shape (N, 3, 3), optional
            IMU orientation of the camera per frame (NaN rows: no prior for that frame).

        Returns
        -------
        self
        """
        t = np.asarray(stamp_ns)
        if t.ndim != 1 or t.dtype.kind not in "iu":
            raise InputError(f"stamp_ns must be (N,) integer nanoseconds, got {t.shape} {t.dtype}")
        if len(depth_m) != t.size:
            raise InputError(f"{t.size} stamps but {len(depth_m)} depth images")
        R = None
        if R_world_cam_prior is not None:
            R = np.asarray(R_world_cam_prior, dtype=np.float64)
            if R.shape != (t.size, 3, 3):
                raise InputError(f"R_world_cam_prior must be ({t.size}, 3, 3), got {R.shape}")
        self.reset()
        for k in range(t.size):
            self.update(t[k], depth_m[k], camera, None if R is None else R[k])
        return self.finish()
