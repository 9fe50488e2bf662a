"""Depth image -> cropped points -> voxel centroids -> normals, vectorised.

Speed notes (measured on the 2-core target machine, numpy 2.4): element-wise operations on
1-D arrays of ~10k values cost ~2 us, ``np.bincount`` ~10 us, while reductions over the short
axis of an (N, 3) array and fancy row indexing of 2-D arrays cost 100-200 us. So coordinates
are kept as separate contiguous 1-D arrays, voxels are found with a dense linear key on a
grid fixed by the camera's field of view and the crop (``bincount`` + a look-up table, no
sort), and neighbourhood sums use ``np.take`` on flat look-up tables.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix

try:  # scipy's C++ CSR x dense kernel (private module, stable for years): see _normals
    from scipy.sparse._sparsetools import csr_matvecs as _csr_matvecs
except ImportError:  # pragma: no cover - fall back to the public csr_matrix product
    _csr_matvecs = None

from vdga._errors import ConfigError
from vdga.geometry import PinholeCamera
from vdga.ground._config import GroundConfig

__all__ = ["VoxelCloud", "VoxelGrid", "auto_stride", "smallest_eigvec_sym3"]

# The 27 offsets of a 3 x 3 x 3 block, as (dx, dy, dz).
_OFFSETS27 = np.stack(np.meshgrid([-1, 0, 1], [-1, 0, 1], [-1, 0, 1], indexing="ij"), -1).reshape(
    -1, 3
)


# Look-up tables are int32 arrays of the grid's size: 64 M cells = 256 MB at most.
_MAX_GRID_CELLS = 64_000_000

# Row pairs and cyclic component orders of the cross products in smallest_eigvec_sym3.
_PAIR0 = np.array([0, 0, 1])
_PAIR1 = np.array([1, 2, 2])
_CYC1 = np.array([1, 2, 0])
_CYC2 = np.array([2, 0, 1])
# Upper-triangle index pairs of a symmetric 3x3 matrix: 00, 01, 02, 11, 12, 22.
_I6 = np.array([0, 0, 0, 1, 1, 2])
_J6 = np.array([0, 1, 2, 1, 2, 2])


def auto_stride(camera: PinholeCamera, config: GroundConfig) -> int:
    """Pixel stride leaving ``config.samples_per_voxel`` pixels across a voxel at ``crop_m``.

    A pixel's footprint at z-depth ``crop_m`` is ``crop_m / f`` (f the larger focal length);
    voxel centroids barely change while a voxel still holds several pixels per side.
    """
    if config.pixel_stride > 0:
        return config.pixel_stride
    footprint = config.crop_m / max(camera.fx, camera.fy)
    return max(1, math.floor(config.voxel_m / (config.samples_per_voxel * footprint)))


class VoxelGrid:
    """The fixed voxel grid of one camera, crop, voxel size and stride (built once, cached).

    Parameters
    ----------
    camera : PinholeCamera
        Intrinsics; its cached undistorted rays are subsampled by ``stride``.
    config : GroundConfig
        Crop, voxel and normal-neighbourhood sizes.
    stride : int
        Pixel stride.
    """

    def __init__(self, camera: PinholeCamera, config: GroundConfig, stride: int) -> None:
        rays = camera.rays
        self.camera = camera
        self.stride = stride
        self.rx = np.ascontiguousarray(rays[::stride, ::stride, 0])
        self.ry = np.ascontiguousarray(rays[::stride, ::stride, 1])
        v = config.voxel_m
        self.inv_voxel = 1.0 / v
        crop = config.crop_m
        # Points with 0 < z <= crop lie inside z * [min ray, max ray]; the grid covers that box.
        lo = np.array([min(0.0, self.rx.min()) * crop, min(0.0, self.ry.min()) * crop, 0.0])
        hi = np.array([max(0.0, self.rx.max()) * crop, max(0.0, self.ry.max()) * crop, crop])
        self.origin = np.floor(lo * self.inv_voxel) - 1.0  # in voxel units
        self.dims = (np.floor(hi * self.inv_voxel) - self.origin + 2).astype(np.int64)
        self.size = int(np.prod(self.dims))
        if self.size > _MAX_GRID_CELLS:
            raise ConfigError(
                f"ground voxel grid of {self.dims.tolist()} cells ({self.size:.3g}) for this camera "
                f"is too large: increase voxel_m ({v}) or decrease crop_m ({crop})"
            )
        # Normal neighbourhood: 3x3x3 block of cells of f voxels (see GroundConfig).
        self.f = max(1, round(config.normal_radius_m / (1.5 * v)))
        self.cdims = self.dims // self.f + 3
        self.csize = int(np.prod(self.cdims))
        o = _OFFSETS27
        self.coffsets = (o[:, 0] + self.cdims[0] * (o[:, 1] + self.cdims[1] * o[:, 2])).astype(
            np.int64
        )
        self.voffsets = (o[:, 0] + self.dims[0] * (o[:, 1] + self.dims[1] * o[:, 2])).astype(
            np.int64
        )
        # Look-up tables key -> index, kept at -1 between frames: each frame sets and then
        # resets only its own entries (refilling 40k entries per frame costs more than the
        # rest of the voxel stage). Not thread-safe: one grid per estimator instance.
        self.vlut = np.full(self.size, -1, dtype=np.int32)
        self.clut = np.full(self.csize, -1, dtype=np.int32)
        # int32 indices: scipy.sparse would otherwise copy int64 ones down to int32.
        self.ones = np.ones(0)


@dataclass
class VoxelCloud:
    """Voxel-downsampled cloud of one frame (arrays in frame C, metres).

    Attributes
    ----------
    n_points : int
        Back-projected points inside the crop (after the pixel stride).
    keys : ndarray, shape (M,), int64
        Linear voxel keys (sorted).
    counts : ndarray, shape (M,), float64
        Points per voxel.
    centroids : ndarray, shape (M, 3), float64
        Voxel centroids.
    normals : ndarray, shape (M, 3), float64
        Unit normals (sign arbitrary), from the voxel's neighbourhood.
    curvature : ndarray, shape (M,), float64
        Surface variation ``lambda_min / (sum of eigenvalues)`` of that neighbourhood.
    """

    n_points: int
    keys: np.ndarray
    counts: np.ndarray
    centroids: np.ndarray
    normals: np.ndarray
    curvature: np.ndarray


def smallest_eigvec_sym3(a00, a01, a02, a11, a12, a22):
    """Smallest eigenvalue and its unit eigenvector of many symmetric 3x3 matrices.

    Closed form (trigonometric solution of the characteristic cubic, then the largest cross
    product of two rows of ``A - lambda I``). ``np.linalg.eigh`` on a stack of (M, 3, 3)
    matrices costs ~0.7 ms for M = 1000 here (one LAPACK call per matrix); this is ~10x
    faster and accurate to ~1e-7 rad for the well-separated smallest eigenvalue of a plane.

    Parameters
    ----------
    a00, a01, a02, a11, a12, a22 : ndarray, shape (M,)
        Upper triangle of the matrices.

    Returns
    -------
    lam : ndarray, shape (M,)
        Smallest eigenvalue.
    vec : ndarray, shape (M, 3)
        Unit eigenvector (NaN where the matrix is degenerate, e.g. all zero).
    """
    q = (a00 + a11 + a22) * (1.0 / 3.0)
    b00, b11, b22 = a00 - q, a11 - q, a22 - q
    p1 = a01 * a01 + a02 * a02 + a12 * a12
    p = np.sqrt((b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * p1) * (1.0 / 6.0))
    det = (
        b00 * (b11 * b22 - a12 * a12)
        - a01 * (a01 * b22 - a12 * a02)
        + a02 * (a01 * a12 - b11 * a02)
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        r = det / (2.0 * p * p * p)
    np.clip(r, -1.0, 1.0, out=r)
    r[~(p > 0)] = 0.0  # isotropic or zero matrix (and NaN): any vector; NaN handled below
    lam = q + 2.0 * p * np.cos(np.arccos(r) * (1.0 / 3.0) + 2.0 * np.pi / 3.0)
    # Rows of A - lam I (rows, components, K); the eigenvector is orthogonal to all of them,
    # so take the longest of the three pairwise cross products.
    R = np.array([[a00 - lam, a01, a02], [a01, a11 - lam, a12], [a02, a12, a22 - lam]])
    U = R[_PAIR0]
    V = R[_PAIR1]
    C = U[:, _CYC1] * V[:, _CYC2] - U[:, _CYC2] * V[:, _CYC1]
    nn = np.einsum("pck,pck->pk", C, C)
    best = nn.argmax(axis=0)
    ar = np.arange(a00.size)
    vec = C[best, :, ar]
    with np.errstate(divide="ignore", invalid="ignore"):
        vec /= np.sqrt(nn[best, ar])[:, None]
    return lam, vec


def voxelize(depth: np.ndarray, scale: float, grid: VoxelGrid, config: GroundConfig) -> VoxelCloud:
    """Crop, back-project, voxelise and estimate normals for one (already validated) frame.

    Parameters
    ----------
    depth : ndarray, shape (H, W)
        Z-depth, float (metres) or integer (units of ``1 / scale`` metres).
    scale : float
        Metres per depth unit (1.0 for float input).
    grid : VoxelGrid
        Grid of this camera and stride.
    config : GroundConfig
        Crop, voxel and neighbourhood settings.
    """
    s = grid.stride
    zs = depth[::s, ::s]
    lo = config.min_depth_m / scale
    hi = config.crop_m / scale
    mask = (zs > lo) & (zs <= hi)  # NaN and inf fail both comparisons' conjunction
    z = zs[mask].astype(np.float64)
    if scale != 1.0:
        z *= scale
    n = z.size
    if n == 0:
        e = np.empty(0)
        return VoxelCloud(0, e.astype(np.int64), e, e.reshape(0, 3), e.reshape(0, 3), e)
    x = grid.rx[mask] * z
    y = grid.ry[mask] * z
    iv = grid.inv_voxel
    ox, oy, oz = grid.origin
    nx, ny, _ = grid.dims
    ix = (x * iv - ox).astype(np.int64)
    iy = (y * iv - oy).astype(np.int64)
    iz = (z * iv - oz).astype(np.int64)
    key = ix + nx * (iy + ny * iz)
    counts_all = np.bincount(key, minlength=grid.size)
    keys = np.flatnonzero(counts_all > 0)  # ~4x faster than on the ints
    m = keys.size
    lut = grid.vlut
    lut[keys] = np.arange(m, dtype=np.int32)
    try:
        inv = lut[key]
        counts = counts_all[keys].astype(np.float64)
        cx = np.bincount(inv, x, m) / counts
        cy = np.bincount(inv, y, m) / counts
        cz = np.bincount(inv, z, m) / counts
        cen = np.stack([cx, cy, cz], 1)
        normals, curvature = _normals(keys, cen, grid)
    finally:
        lut[keys] = -1
    return VoxelCloud(n, keys, counts, cen, normals, curvature)


def _normals(keys, cen, grid: VoxelGrid):
    """Normals of voxel centroids (M, 3) from the 3x3x3 block of cells around each voxel's cell."""
    m = keys.size
    f = grid.f
    # Centre the coordinates (float64 sums of products then stay exact to ~1e-12 m^2).
    p = cen - cen.mean(axis=0)
    if f == 1:
        # Cells are voxels, and grid.vlut already maps their keys (set by voxelize).
        lut, cell_keys, vcell = grid.vlut, keys, None
        offsets = grid.voffsets
        mom = np.concatenate([np.ones((m, 1)), p, p[:, _I6] * p[:, _J6]], axis=1)
    else:
        nx, ny, _ = grid.dims
        kx = keys % nx
        kyz = keys // nx
        ky = kyz % ny
        kz = kyz // ny
        cnx, cny, _ = grid.cdims
        ckey = (kx // f + 1) + cnx * ((ky // f + 1) + cny * (kz // f + 1))
        ccount = np.bincount(ckey, minlength=grid.csize)
        cell_keys = np.flatnonzero(ccount > 0)
        lut, offsets = grid.clut, grid.coffsets
        lut[cell_keys] = np.arange(cell_keys.size, dtype=np.int32)
        vcell = lut[ckey]
        k = cell_keys.size
        w = np.concatenate([p, p[:, _I6] * p[:, _J6]], axis=1)
        mom = np.stack(
            [ccount[cell_keys].astype(np.float64)]
            + [np.bincount(vcell, w[:, j], k) for j in range(9)],
            1,
        )
    k = cell_keys.size
    # Neighbourhood sums as one sparse (K x K) 0/1 matrix times the (K, 10) moments: the
    # rows' neighbours come from the look-up table at the 27 offsets (-1 = empty cell).
    nb = lut[cell_keys[:, None] + offsets[None, :]]  # (K, 27)
    if f != 1:
        lut[cell_keys] = -1
    # Every row keeps its 27 slots; empty ones point at an extra all-zero row K (no boolean
    # compaction, and indptr is a plain range).
    cols = np.where(nb < 0, np.int32(k), nb).ravel()
    nnb = offsets.size
    if grid.ones.size < cols.size:
        grid.ones = np.ones(2 * cols.size)
    indptr = np.arange(0, nnb * k + 1, nnb, dtype=np.int32)
    mom_ext = np.concatenate([mom, np.zeros((1, 10))])  # (K + 1, 10), C order
    if _csr_matvecs is not None:
        # scipy's own CSR kernel without csr_matrix's per-call format checks (~0.1 ms here,
        # more than the product itself); the arrays are valid CSR by construction.
        s = np.zeros((k, 10))
        _csr_matvecs(k, k + 1, 10, indptr, cols, grid.ones[: cols.size], mom_ext.ravel(), s.ravel())
    else:
        adj = csr_matrix((grid.ones[: cols.size], cols, indptr), shape=(k, k + 1))
        s = adj @ mom_ext  # (K, 10)
    cnt = s[:, 0]
    s = s[:, 1:] / cnt[:, None]
    e = s[:, :3]
    # Covariance upper triangles (00, 01, 02, 11, 12, 22), one row each: (6, K).
    a = np.ascontiguousarray((s[:, 3:] - e[:, _I6] * e[:, _J6]).T)
    lam, vec = smallest_eigvec_sym3(*a)
    tr = a[0] + a[3] + a[5]
    with np.errstate(divide="ignore", invalid="ignore"):
        curv = lam / tr
    # Fewer than 3 neighbours, or no spread: no normal.
    bad = (cnt < 3) | ~(tr > 0) | ~np.isfinite(vec[:, 0])
    vec[bad] = np.nan
    curv[bad] = 1.0
    if vcell is None:
        return vec, curv
    return vec[vcell], curv[vcell]
