"""ToF depth rendering by ray casting (Open3D ``RaycastingScene``) with a noise model.

All rays of a frame go to Open3D in one call. Rays are the camera's z = 1 rays
(:attr:`PinholeCamera.rays`) rotated into the world, so the hit parameter ``t_hit`` *is* the
z-depth. Each moving mesh (the subject's shoes, the other shank) lives in its own scene in
its own frame; the rays that can see it (its projected bounding box) are moved into that
frame (rigid motions keep ``t_hit``) and the nearer hit wins.

Noise model (vectorised over the image), with r the radial range and cos the incidence:
range limits, ``sigma = (sigma0 + k r^2) / sqrt(cos)`` Gaussian range noise, a per-pixel
fixed-pattern offset, a systematic wiggling error ``A sin(2 pi r / period)``, a multipath
bias ``b (1 - cos)``, grazing and random dropouts, flying pixels at depth edges (a random mix
of the two depths); the amplitude image is ``gain * albedo * cos / r^2`` with relative noise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdga.geometry import PinholeCamera
from vdga.sim._config import DepthSimConfig
from vdga.sim._terrain import MeshPart

__all__ = ["DepthRenderer", "RenderedFrame", "render_depth"]


@dataclass(frozen=True)
class RenderedFrame:
    """One rendered frame.

    Attributes
    ----------
    depth_m : ndarray, shape (H, W), float32
        Noisy z-depth in metres (frame C), NaN where invalid.
    intensity : ndarray, shape (H, W), uint16
        Amplitude image (0 where nothing returns light).
    true_depth_m : ndarray, shape (H, W), float32
        Noise-free z-depth, inf where no surface is hit.
    plane_id : ndarray, shape (H, W), int32
        Ground piece hit by each pixel (index into the terrain planes), -1 otherwise.
    """

    depth_m: np.ndarray
    intensity: np.ndarray
    true_depth_m: np.ndarray
    plane_id: np.ndarray


def _scene(part: MeshPart):
    import open3d as o3d

    mesh = o3d.t.geometry.TriangleMesh()
    mesh.vertex.positions = o3d.core.Tensor(np.ascontiguousarray(part.vertices, dtype=np.float32))
    mesh.triangle.indices = o3d.core.Tensor(np.ascontiguousarray(part.triangles, dtype=np.int32))
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(mesh)
    return scene


class DepthRenderer:
    """Renders depth and amplitude images of a static mesh plus optional moving meshes.

    Parameters
    ----------
    camera : PinholeCamera
        Intrinsics (distortion is honoured through the camera's rays).
    static : MeshPart
        World-frame mesh (terrain).
    moving : MeshPart, list of MeshPart, or None
        Meshes in their own frames (shoes in foot frames, a shank in its frame), each placed
        per frame by its pose.
    config : DepthSimConfig
        Noise model and range limits.
    seed : int
        Seed of the fixed-pattern offsets (per camera, not per frame).
    """

    def __init__(
        self,
        camera: PinholeCamera,
        static: MeshPart,
        moving: MeshPart | list[MeshPart] | None = None,
        config: DepthSimConfig = DepthSimConfig(),  # noqa: B008 (frozen dataclass)
        seed: int = 0,
    ) -> None:
        self.camera = camera
        self.config = config
        self._static = static
        self._moving = (
            [] if moving is None else [moving] if isinstance(moving, MeshPart) else list(moving)
        )
        self._scene_s = _scene(static)
        self._scenes_m = [_scene(m) for m in self._moving]
        rays = camera.rays.reshape(-1, 3).astype(np.float32)
        self._rays_c = rays
        self._ray_norm_flat = np.linalg.norm(rays, axis=1)
        self._ray_norm = self._ray_norm_flat.reshape(camera.height, camera.width)
        self._ray_buf = np.empty((len(rays), 6), dtype=np.float32)  # reused by every cast
        # The sensor's fixed-pattern range offsets: one draw per camera, constant per pixel.
        self._fpn = (
            config.fixed_pattern_sd_m
            * np.random.default_rng(seed).standard_normal((camera.height, camera.width))
        ).astype(np.float32)
        self._corners = []
        for m in self._moving:
            lo, hi = m.vertices.min(axis=0), m.vertices.max(axis=0)
            self._corners.append(
                np.array(
                    [
                        [x, y, z]
                        for x in (lo[0], hi[0])
                        for y in (lo[1], hi[1])
                        for z in (lo[2], hi[2])
                    ]
                )
            )

    def _cast(self, scene, origin: np.ndarray, dirs: np.ndarray):
        import open3d as o3d

        r = self._ray_buf[: len(dirs)]
        r[:, :3] = origin
        r[:, 3:] = dirs
        out = scene.cast_rays(o3d.core.Tensor(r), nthreads=self.config.raycast_threads)
        return out["t_hit"].numpy(), out["primitive_ids"].numpy(), out["primitive_normals"].numpy()

    def _window(
        self, corners_m: np.ndarray, T_cam_moving: np.ndarray
    ) -> tuple[slice, slice] | None:
        """Image rows/columns that can see a moving mesh (its projected bounding box)."""
        corners = corners_m @ T_cam_moving[:3, :3].T + T_cam_moving[:3, 3]
        if np.all(corners[:, 2] <= 1e-3):
            return None
        cam = self.camera
        if np.any(corners[:, 2] <= 1e-3):  # straddles the image plane: be conservative
            return slice(0, cam.height), slice(0, cam.width)
        uv = cam.project(corners)
        u0, v0 = np.floor(uv.min(axis=0)).astype(int) - 2
        u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + 3
        u0, v0 = max(u0, 0), max(v0, 0)
        u1, v1 = min(u1, cam.width), min(v1, cam.height)
        if u0 >= u1 or v0 >= v1:
            return None
        return slice(v0, v1), slice(u0, u1)

    def true_depth(self, T_world_cam: np.ndarray, T_world_moving=None):
        """Noise-free z-depth (H, W) (inf = no hit), |cos incidence| (H, W), albedo (H, W),
        ground-piece id (H, W). ``T_world_moving``: one (4, 4) pose per moving mesh (a list,
        or one array for a single mesh; None leaves them out)."""
        H, W = self.camera.height, self.camera.width
        R, o = T_world_cam[:3, :3], T_world_cam[:3, 3]
        dirs = self._rays_c @ R.T.astype(np.float32)
        t, prim, nrm = self._cast(self._scene_s, o, dirs)
        hit = prim != np.uint32(0xFFFFFFFF)
        pid = np.full(t.shape, -1, dtype=np.int32)
        alb = np.zeros(t.shape, dtype=np.float32)
        pid[hit] = self._static.plane_id[prim[hit]]
        alb[hit] = self._static.albedo[prim[hit]]
        # |n . d| / |d|; rotations keep |d| = |camera ray|.
        cos = np.abs(np.einsum("ij,ij->i", nrm, dirs)) / self._ray_norm_flat
        t, cos, alb, pid = (x.reshape(H, W) for x in (t, cos, alb, pid))
        if T_world_moving is None or not self._moving:
            return t, cos, alb, pid
        poses = [T_world_moving] if np.ndim(T_world_moving) == 2 else list(T_world_moving)
        T_cw = np.linalg.inv(T_world_cam)
        for mesh, scene, corners, T_wm in zip(
            self._moving, self._scenes_m, self._corners, poses, strict=True
        ):
            win = self._window(corners, T_cw @ T_wm)
            if win is None:
                continue
            Rm, om = T_wm[:3, :3], T_wm[:3, 3]
            d = dirs.reshape(H, W, 3)[win].reshape(-1, 3)
            # Rays into the moving frame: o_M = Rm^T (o - om), d_M = Rm^T d (= d @ Rm).
            dm = d @ Rm.astype(np.float32)
            tm, primm, nrmm = self._cast(scene, Rm.T @ (o - om), dm)
            shape = t[win].shape
            tm = tm.reshape(shape)
            near = tm < t[win]
            cos_m = np.abs(np.einsum("ij,ij->i", nrmm, dm)).reshape(shape) / self._ray_norm[win]
            hitm = primm.reshape(shape)
            t[win] = np.where(near, tm, t[win])
            pid[win] = np.where(near, -1, pid[win])
            alb[win] = np.where(near, mesh.albedo[np.where(near, hitm, 0)], alb[win])
            cos[win] = np.where(near, cos_m, cos[win])
        return t, cos, alb, pid

    def render(
        self,
        T_world_cam: np.ndarray,
        T_world_moving=None,
        rng: np.random.Generator | None = None,
        noise: bool = True,
    ) -> RenderedFrame:
        """Render one frame at camera pose ``T_world_cam`` (4, 4), the moving meshes at
        ``T_world_moving`` (one (4, 4) pose per mesh); ``noise=False`` gives the ideal sensor
        (range limits only)."""
        c = self.config
        z, cos, alb, pid = self.true_depth(T_world_cam, T_world_moving)
        r = z * self._ray_norm
        valid = np.isfinite(z) & (r >= c.min_range_m) & (r <= c.max_range_m)
        safe_r = np.where(valid, r, np.float32(1.0)).astype(np.float32)
        amp = c.intensity_gain * alb * np.maximum(cos, 0.0) / safe_r**2
        if not noise:
            depth = np.where(valid, z, np.nan).astype(np.float32)
            inten = np.where(valid, np.clip(amp, 0, 65535), 0).astype(np.uint16)
            return RenderedFrame(depth, inten, z.astype(np.float32), pid)
        rng = rng if rng is not None else np.random.default_rng()
        H, W = z.shape
        f32 = np.float32
        valid &= cos >= c.min_cos_incidence
        # Range noise grows with range and with grazing incidence (less returned light).
        cos_c = np.maximum(cos, f32(c.min_cos_incidence))
        sigma = (f32(c.noise_sigma0_m) + f32(c.noise_sigma_per_m2) * safe_r * safe_r) / np.sqrt(
            cos_c
        )
        r_noisy = safe_r + sigma * rng.standard_normal((H, W), dtype=f32) + self._fpn
        if c.multipath_bias_m:
            r_noisy += f32(c.multipath_bias_m) * (1.0 - cos)
        if c.wiggle_amplitude_m:
            r_noisy += f32(c.wiggle_amplitude_m) * np.sin(
                f32(2 * np.pi / c.wiggle_period_m) * safe_r
            )
        zn = r_noisy / self._ray_norm
        # Flying pixels: at a depth edge the pixel integrates both surfaces. Find the
        # neighbour with the largest depth step; only edge pixels draw random numbers.
        zf = np.where(np.isfinite(z), z, f32(2.0 * c.max_range_m)).astype(f32)
        pad = np.pad(zf, 1, mode="edge")
        dmax = np.zeros_like(zf)
        for nb in (pad[:-2, 1:-1], pad[2:, 1:-1], pad[1:-1, :-2], pad[1:-1, 2:]):
            d = nb - zf
            dmax = np.where(np.abs(d) > np.abs(dmax), d, dmax)
        ev, eu = np.nonzero(np.abs(dmax) > f32(c.edge_threshold_m) * (1.0 + zf))
        keep = valid.copy()
        if len(ev):
            fly = rng.random(len(ev)) < c.flying_pixel_prob
            ev, eu = ev[fly], eu[fly]
            zmix = zf[ev, eu] + rng.random(len(ev)).astype(f32) * dmax[ev, eu]
            rmix = zmix * self._ray_norm[ev, eu]
            zn[ev, eu] = zmix
            keep[ev, eu] = (rmix >= c.min_range_m) & (rmix <= c.max_range_m)
        if c.dropout_prob > 0:
            n_drop = rng.binomial(H * W, c.dropout_prob)
            drop = rng.integers(0, H * W, n_drop)
            keep.reshape(-1)[drop] = False
        depth = np.where(keep, zn, f32(np.nan)).astype(f32)
        amp_n = amp * (1.0 + f32(c.intensity_noise_rel) * rng.standard_normal((H, W), dtype=f32))
        inten = np.where(valid, np.clip(amp_n, 0, 65535), 0).astype(np.uint16)
        return RenderedFrame(depth, inten, z.astype(np.float32), pid)


def render_depth(
    camera: PinholeCamera,
    mesh: MeshPart,
    T_world_cam: np.ndarray,
    config: DepthSimConfig = DepthSimConfig(),  # noqa: B008 (frozen)
    *,
    noise: bool = True,
    seed: int | None = 0,
) -> RenderedFrame:
    """Render one depth frame of a world-frame mesh (convenience; reuse a
    :class:`DepthRenderer` for many frames).

    Parameters
    ----------
    camera : PinholeCamera
        Intrinsics.
    mesh : MeshPart
        Triangles in W (e.g. ``Terrain.mesh`` or :func:`vdga.sim.box_mesh`).
    T_world_cam : ndarray, shape (4, 4)
        Camera pose (frame C into W).
    config : DepthSimConfig
        Noise model.
    noise : bool
        False for the ideal sensor.
    seed : int or None
        Noise seed.
    """
    return DepthRenderer(camera, mesh, None, config).render(
        np.asarray(T_world_cam, dtype=float), None, np.random.default_rng(seed), noise
    )
