"""Ground plane on the organised depth image: window moments, patch normals, RANSAC.

The depth image is already a grid, so neighbourhoods need no search. The strided, cropped
pixels' back-projected coordinates and their products (10 channels: count, x, y, z, xx, xy,
xz, yy, yz, zz) are summed over a ``k x k`` window centred on every ``patch_step``-th pixel
(the patches, overlapping like a voxel's 27-neighbourhood) by two products with 0/1 band
matrices (the window is a separable box; rows then columns, all channels in one BLAS call
each). Each patch's window gives its mean and covariance; its normal is the covariance's
smallest eigenvector by two products with the adjugate (``adj(C) = det(C) C^-1`` keeps
the normal and scales every other direction by ``lambda_min / lambda_other``), i.e. ~20
array operations instead of an eigen solver. Every plane fit is a total least squares on
the sum of the selected windows' moments (one matrix-vector product and a closed-form 3x3
eigenvalue).

Speed notes (numpy 2.x, one thread): a 224x171 frame at stride 3 is a 57 x 75 grid, ~470
patches; numpy's per-call overhead (~1-3 us) dominates, so the method is a fixed count of
~120 small array operations per frame, with no per-point Python, look-up tables or sorting.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from vdga.conventions import FrameStatus
from vdga.geometry import PinholeCamera
from vdga.ground._cloud import auto_stride
from vdga.ground._config import GroundConfig
from vdga.ground._plane import PlaneEstimate
from vdga.ground._ransac import _unbend

__all__ = ["ImageGrid", "PatchCloud", "fit_patches", "patches"]

# Upper triangle (00, 01, 02, 11, 12, 22) of a symmetric 3x3 matrix.
_I6 = np.array([0, 0, 0, 1, 1, 2])
_J6 = np.array([0, 1, 2, 1, 2, 2])
_SYM = np.array([[0, 1, 2], [1, 3, 4], [2, 4, 5]])
_SYM9 = _SYM.ravel()
# Adjugate of a symmetric 3x3 from its upper triangle: adj_k = c[A1] c[A2] - c[A3] c[A4].
_A1 = np.array([3, 2, 1, 0, 1, 0])
_A2 = np.array([5, 4, 4, 5, 2, 3])
_A3 = np.array([4, 1, 2, 2, 0, 1])
_A4 = np.array([4, 5, 3, 2, 4, 1])


class ImageGrid:
    """The strided rays and window of one camera, config and stride (built once, cached).

    Parameters
    ----------
    camera : PinholeCamera
        Intrinsics (its cached undistorted rays are subsampled by ``stride``).
    config : GroundConfig
        Window and patch sizes.
    stride : int
        Pixel stride.
    """

    def __init__(self, camera: PinholeCamera, config: GroundConfig, stride: int) -> None:
        rays = camera.rays
        self.camera = camera
        self.stride = stride
        self.rx = np.ascontiguousarray(rays[::stride, ::stride, 0], dtype=np.float32)
        self.ry = np.ascontiguousarray(rays[::stride, ::stride, 1], dtype=np.float32)
        # Window and patch step are given at the automatic stride; another stride keeps
        # their size in pixels of the full image (so in metres).
        f = auto_stride(camera, replace(config, pixel_stride=0)) / stride
        self.window = max(3, 2 * round(0.5 * (config.window_px * f - 1)) + 1)
        self.step = max(1, round(config.patch_step * f))
        # Offset of the summed z (0: OpenCV's box filter accumulates in double, and a float32
        # window sum of z^2 <= crop^2 is exact to ~1e-7 m^2, far below a window's spread).
        self.z0 = 0.0
        # A patch needs most of its window valid (border and hole windows are lopsided).
        self.min_count = max(3.0, config.min_window_fraction * self.window**2)
        # Window sums at the patch centres as two products with 0/1 band matrices (rows,
        # then columns): the windows are separable boxes, and two BLAS calls on all ten
        # channels at once cost less than a box filter over every pixel and a subsampling.
        h, w = self.rx.shape
        self.rows = _band(h, self.window, self.step)  # (gh, h)
        self.cols = _band(w, self.window, self.step).T.copy()  # (w, gw)
        self.buf = np.empty((h, 10, w), dtype=np.float32)


def _band(n: int, k: int, q: int) -> np.ndarray:
    """(ceil(n / q), n) float32: row i sums the k pixels centred on pixel q // 2 + q i."""
    c = np.arange(q // 2, n, q)
    j = np.arange(n)
    return (np.abs(j[None, :] - c[:, None]) <= k // 2).astype(np.float32)


@dataclass
class PatchCloud:
    """Patches of one frame on the patch grid (frame C, metres), planar arrays.

    Every array covers the whole patch grid (G patches); ``valid`` says which patches exist
    (their window is valid enough), the others carry NaN normals and are never inliers.

    Attributes
    ----------
    n_points : int
        Strided pixels inside the crop.
    valid : ndarray, shape (G,), bool
        Patches with at least ``min_window_fraction`` of their window in the crop.
    n_valid : int
        ``valid.sum()``.
    counts : ndarray, shape (G,), float64
        Valid pixels in each patch's window.
    P : ndarray, shape (3, G), float64
        Window means (the patch's point).
    N : ndarray, shape (3, G), float64
        Unit normals oriented toward the camera (NaN for invalid patches).
    curvature : ndarray, shape (G,), float64, or None
        ``lambda_min / trace`` of the window's covariance (only computed when the config
        uses it: ``inlier_rule="pcl"`` or ``refit_max_curvature < 1``).
    moments : ndarray, shape (10, G), float64
        Window sums of 1, x, y, z - z0 and the products (00, 01, 02, 11, 12, 22) of
        (x, y, z - z0): the plane fit over any set of patches is a sum of their columns.
    z0 : float
        Offset of the summed z coordinates, metres.
    grid_shape : tuple of int
        Rows and columns of the patch grid.
    PN : ndarray, shape (6, G), float64
        ``P`` and ``N`` stacked (they are views of it).
    """

    n_points: int
    valid: np.ndarray
    n_valid: int
    counts: np.ndarray
    P: np.ndarray
    N: np.ndarray
    curvature: np.ndarray
    moments: np.ndarray
    z0: float
    grid_shape: tuple
    PN: np.ndarray | None = None


def _empty(n_points: int, z0: float) -> PatchCloud:
    e = np.empty(0)
    return PatchCloud(
        n_points, e.astype(bool), 0, e, e.reshape(3, 0), e.reshape(3, 0), e, e.reshape(10, 0),
        z0, (0, 0),
    )  # fmt: skip


def patches(depth: np.ndarray, scale: float, grid: ImageGrid, config: GroundConfig) -> PatchCloud:
    """Crop, back-project, box-filter and estimate the patch normals of one validated frame.

    Parameters
    ----------
    depth : ndarray, shape (H, W)
        Z-depth, float (metres) or integer (units of ``1 / scale`` metres).
    scale : float
        Metres per depth unit (1.0 for float input).
    grid : ImageGrid
        Rays and window of this camera and stride.
    config : GroundConfig
        Crop settings.
    """
    s = grid.stride
    z = depth[::s, ::s].astype(np.float32)
    if scale != 1.0:
        z *= np.float32(scale)
    valid = (z > config.min_depth_m) & (z <= config.crop_m)  # NaN and inf fail
    n_points = int(np.count_nonzero(valid))
    if n_points < 3:
        return _empty(n_points, grid.z0)
    z = np.where(valid, z, np.float32(0.0))
    # Ten channels (count, coordinates, products) side by side in one (h, 10, w) buffer.
    b = grid.buf
    b[:, 0] = valid
    x = np.multiply(grid.rx, z, out=b[:, 1])
    y = np.multiply(grid.ry, z, out=b[:, 2])
    b[:, 3] = z
    np.multiply(x, x, out=b[:, 4])
    np.multiply(x, y, out=b[:, 5])
    np.multiply(x, z, out=b[:, 6])
    np.multiply(y, y, out=b[:, 7])
    np.multiply(y, z, out=b[:, 8])
    np.multiply(z, z, out=b[:, 9])
    h, _, w = b.shape
    gh, gw = grid.rows.shape[0], grid.cols.shape[1]
    S = (grid.rows @ b.reshape(h, 10 * w)).reshape(gh * 10, w) @ grid.cols  # (gh * 10, gw)
    gshape = (gh, gw)
    mom = np.ascontiguousarray(S.reshape(gh, 10, gw).transpose(1, 0, 2), dtype=np.float64)
    mom = mom.reshape(10, -1)
    cnt = mom[0]
    q, o = grid.step, grid.step // 2
    ok = valid[o::q, o::q].ravel() & (cnt >= grid.min_count)
    n_valid = int(np.count_nonzero(ok))
    if n_valid == 0:
        return _empty(n_points, grid.z0)
    inv = np.where(ok, 1.0 / cnt, np.nan)  # NaN marks invalid patches all the way through
    m = mom[1:4] * inv
    C = mom[4:] * inv - m[_I6] * m[_J6]  # (6, G) covariance upper triangles
    # The adjugate adj(C) = det(C) C^-1 has C's eigenvectors with eigenvalues
    # (l2 l3, l1 l3, l1 l2): multiplying by it suppresses every direction but the normal by
    # l1 / l2 (~0.01-0.1 for a noisy patch); two products from the ray toward the camera
    # (never perpendicular to a visible surface's normal; and adj(C) is positive
    # semi-definite, so the result stays on the camera's side): two products leave
    # (l1/l2)^2 tan(incidence), <= 0.5 deg even on far, grazing patches. These normals only
    # make hypotheses and the 20 deg normal test; every plane comes from the exact fit on the
    # summed moments (_tls).
    A = (C[_A1] * C[_A2] - C[_A3] * C[_A4])[_SYM9].reshape(3, 3, -1)
    P = m
    x = np.einsum("ijg,jg->ig", A, -P)
    x = np.einsum("ijg,jg->ig", A, x)
    N = x * (1.0 / np.sqrt(np.einsum("ig,ig->g", x, x)))
    PN = np.concatenate([P, N])  # one gather for the scoring subset
    if config.inlier_rule == "pcl" or config.refit_max_curvature < 1.0:
        # Rayleigh quotient = smallest eigenvalue; curvature = lambda_min / trace.
        C9 = C[_SYM9].reshape(3, 3, -1)
        lam = np.einsum("ig,ijg,jg->g", N, C9, N)
        curv = lam / (C[0] + C[3] + C[5])
    else:
        curv = None
    return PatchCloud(n_points, ok, n_valid, cnt, PN[:3], PN[3:], curv, mom, grid.z0, gshape, PN)


def _tls(mom: np.ndarray, sel: np.ndarray, z0: float, full: bool = False):
    """Total-least-squares plane of the windows selected by ``sel`` (G,), from their moments.

    One 3x3 covariance: its eigenvalues in closed form (scalar arithmetic; ``eigh`` costs
    ~20 us of overhead per call here). Returns ``(n, d, eigenvalues (3,) ascending, vec)``
    with ``d >= 0``; ``vec`` (3, 3) are the eigenvectors in columns with ``full`` (else None).
    """
    s = (mom @ sel.astype(np.float64)).tolist()
    w = s[0]
    mx, my, mz = s[1] / w, s[2] / w, s[3] / w
    c00 = s[4] / w - mx * mx
    c01 = s[5] / w - mx * my
    c02 = s[6] / w - mx * mz
    c11 = s[7] / w - my * my
    c12 = s[8] / w - my * mz
    c22 = s[9] / w - mz * mz
    pz = mz + z0
    if full:
        lam, vec = np.linalg.eigh(np.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]]))
        n = vec[:, 0]
    else:
        q = (c00 + c11 + c22) / 3.0
        b00, b11, b22 = c00 - q, c11 - q, c22 - q
        p2 = (b00 * b00 + b11 * b11 + b22 * b22 + 2.0 * (c01 * c01 + c02 * c02 + c12 * c12)) / 6
        p = math.sqrt(p2)
        if not p > 0:
            return np.full(3, np.nan), math.nan, np.zeros(3), None
        det = (
            b00 * (b11 * b22 - c12 * c12)
            - c01 * (c01 * b22 - c12 * c02)
            + c02 * (c01 * c12 - b11 * c02)
        )
        phi = math.acos(max(-1.0, min(1.0, det / (2.0 * p2 * p)))) / 3.0
        l3 = q + 2.0 * p * math.cos(phi)
        l1 = q + 2.0 * p * math.cos(phi + 2.0 * math.pi / 3.0)
        lam = np.array([l1, 3.0 * q - l1 - l3, l3])
        e00, e11, e22 = c00 - l1, c11 - l1, c22 - l1
        # adj(C - l1 I) = mu v v^T: its product with the direction toward the camera.
        nx = -(
            (e11 * e22 - c12 * c12) * mx
            + (c02 * c12 - c01 * e22) * my
            + (c01 * c12 - c02 * e11) * pz
        )
        ny = -(
            (c02 * c12 - c01 * e22) * mx
            + (e00 * e22 - c02 * c02) * my
            + (c01 * c02 - e00 * c12) * pz
        )
        nz = -(
            (c01 * c12 - c02 * e11) * mx
            + (c01 * c02 - e00 * c12) * my
            + (e00 * e11 - c01 * c01) * pz
        )
        nn = math.sqrt(nx * nx + ny * ny + nz * nz)
        if not nn > 0:
            return _tls(mom, sel, z0, full=True)
        n = np.array([nx / nn, ny / nn, nz / nn])
        vec = None
    d = -float(n[0] * mx + n[1] * my + n[2] * pz)
    if d < 0:
        n, d = -n, -d
    return n, d, lam, vec


def _select(pc: PatchCloud, n, d: float, thr: float, cos_thr: float, config: GroundConfig):
    """Inlier mask (G,) and signed distances (G,) of the patches for the plane ``n . x + d``."""
    dist = n @ pc.P + d
    if config.inlier_rule == "and":
        # Normals and the plane's both face the camera: the signed cosine is the test.
        sel = (np.abs(dist) < thr) & (n @ pc.N >= cos_thr)
    else:
        ang = np.arccos(np.clip(np.abs(np.nan_to_num(n @ pc.N)), 0.0, 1.0))
        w = config.normal_distance_weight * (1.0 - pc.curvature)
        sel = (np.abs(w * ang + (1.0 - w) * np.abs(dist)) < thr) & pc.valid
    return sel, dist


def _largest_cluster(pc: PatchCloud, sel: np.ndarray) -> np.ndarray:
    """``sel`` reduced to its largest 8-connected group on the patch grid."""
    import cv2  # only this option needs OpenCV (its import costs ~0.2 s at start-up)

    img = sel.reshape(pc.grid_shape).astype(np.uint8)
    ncomp, labels, stats, _ = cv2.connectedComponentsWithStats(img, connectivity=8)
    if ncomp <= 2:
        return sel
    big = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    return labels.ravel() == big


def fit_patches(
    pc: PatchCloud,
    config: GroundConfig,
    rng: np.random.Generator,
    up_c: np.ndarray | None = None,
    prev: tuple[np.ndarray, float] | None = None,
):
    """Normal-constrained RANSAC and least-squares refits on one frame's patches.

    One-point hypotheses (a patch's mean and normal: a plane of one surface by construction)
    from the patches that can be ground, scored at once on a random subset (MSAC), then
    ``refit_iterations`` total-least-squares refits on the window moments of the inliers,
    each followed by a selection in the tighter refit band, and the kink split of the
    voxel method (:func:`vdga.ground._ransac._unbend`).

    Parameters
    ----------
    pc : PatchCloud
        Patches of the frame, frame C.
    config : GroundConfig
        Thresholds.
    rng : numpy.random.Generator
        Sampling.
    up_c : ndarray, shape (3,), optional
        Unit up direction in C (gravity prior): only patches within ``gravity_max_tilt_deg``
        of it give hypotheses, and only such planes are kept.
    prev : (ndarray (3,), float), optional
        Previous frame's plane ``(normal_c, height_m)``, added as a hypothesis.

    Returns
    -------
    plane : PlaneEstimate
    inlier_mask : ndarray, shape (G,), bool
        All False unless the plane is ``ok``.
    """
    m = pc.n_valid
    none = np.zeros(pc.valid.size, dtype=bool)
    if m < max(3, config.min_inliers):
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, f"{m} patches in the crop"), none
    P, N = pc.P, pc.N
    cos_thr = math.cos(math.radians(config.normal_angle_threshold_deg))
    cos_tilt = math.cos(math.radians(config.gravity_max_tilt_deg))
    # Hypotheses come from patches that could be ground (masks, before any sampling).
    if up_c is not None:
        cand = np.flatnonzero(up_c @ N >= cos_tilt)
    else:
        cand = np.flatnonzero(N[2] == N[2])
    if cand.size == 0:
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, "no patch near horizontal"), none
    g = pc.PN[:, cand[rng.integers(0, cand.size, config.normal_hypotheses)]]
    n = g[3:].T
    d = -np.einsum("ij,ij->j", g[:3], g[3:])
    if prev is not None and (up_c is None or prev[0] @ up_c >= cos_tilt):
        n = np.concatenate([n, prev[0][None, :]])
        d = np.append(d, prev[1])
    # Preemptive scoring on a random subset with MSAC's truncated cost. It is drawn from
    # the whole patch grid (invalid patches score nothing; drawing from the hypothesis
    # candidates only, the near-horizontal patches, let box tops win on cluttered floors);
    # float32 halves the (hypotheses x subset) matrices' traffic.
    G = pc.valid.size
    sub = rng.integers(0, G, config.score_subset) if m > config.score_subset else pc.valid
    PNs = pc.PN[:, sub].astype(np.float32)
    Ps, Ns = PNs[:3], PNs[3:]
    thr = config.distance_threshold_m
    n32 = n.astype(np.float32)
    dist = n32 @ Ps
    dist += d.astype(np.float32)[:, None]
    if config.inlier_rule == "and":
        # thr^2 - dist^2 > 0 is the distance test; the normal test multiplies it in. fmax
        # also zeroes the NaN of invalid patches.
        dist *= dist
        cost = np.float32(thr * thr) - dist
        np.fmax(cost, 0.0, out=cost)
        cost *= n32 @ Ns >= cos_thr
    else:
        ang = np.arccos(np.clip(np.abs(np.nan_to_num(n32 @ Ns)), 0.0, 1.0))
        w = config.normal_distance_weight * (1.0 - pc.curvature[sub])
        inl = np.abs(w * ang + (1.0 - w) * np.abs(dist)) < thr
        cost = np.where(inl, np.float32(thr * thr) - dist * dist, np.float32(0.0))
    score = cost.sum(axis=1)
    best = int(np.argmax(score))
    if not score[best] > 0:
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, "no hypothesis has inliers"), none
    if config.prefer_lowest:
        # A room camera sees tables and seats: among well-supported planes parallel to the
        # best one, take the lowest (farthest below the camera).
        par = np.abs(n @ n[best]) >= cos_thr
        good = par & (score >= config.lowest_min_score_ratio * score[best])
        best = int(np.flatnonzero(good)[np.argmax(d[good])])
    bn, bd = n[best], float(d[best])
    sel, dist = _select(pc, bn, bd, thr, cos_thr, config)
    k = int(np.count_nonzero(sel))
    rthr = min(config.refit_distance_threshold_m, config.distance_threshold_m)
    flat = pc.curvature <= config.refit_max_curvature if config.refit_max_curvature < 1 else None

    def refit(sel):
        bn, bd, lam, _ = _tls(pc.moments, sel, pc.z0)
        sel, dist = _select(pc, bn, bd, rthr, cos_thr, config)
        if flat is not None:
            sel &= flat
        return bn, bd, lam, sel, dist, int(np.count_nonzero(sel))

    lam = None
    for _ in range(config.refit_iterations):
        if k < 3:
            break
        bn, bd, lam, sel, dist, k = refit(sel)
    # Count-weighted squared residuals of the inlier patch means (kink test and quality).
    res, ws = dist[sel], pc.counts[sel]
    sw, ss = float(ws.sum()), float((ws * res * res).sum())
    for _ in range(2 if config.kink_angle_deg > 0 and lam is not None else 0):
        # A plane across a kink (the foot of a ramp) leaves residuals of several mm, a flat
        # floor's patch means ~1 mm: only those are split.
        if k < 6 or ss < sw * config.kink_min_rms_m**2:
            break
        # In-plane axes of the last refit (its inliers differ from sel by a few patches).
        vec = _tls(pc.moments, sel, pc.z0, full=True)[3]
        half = _unbend(P.T, pc.counts, sel, config, vec)
        if half is None:
            break
        sel = _select(pc, half[0], half[1], rthr, cos_thr, config)[0]
        if flat is not None:
            sel &= flat
        if np.count_nonzero(sel) < 3:
            k = 0
            break
        bn, bd, lam, sel, dist, k = refit(sel)
        res, ws = dist[sel], pc.counts[sel]
        sw, ss = float(ws.sum()), float((ws * res * res).sum())
    if config.largest_cluster and k >= 3:
        sel = _largest_cluster(pc, sel)
        k = int(np.count_nonzero(sel))
        lam = None
    if k < config.min_inliers:
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, f"{k} inliers"), none
    if lam is None:
        bn, bd, lam, _ = _tls(pc.moments, sel, pc.z0)
        res, ws = bn @ P[:, sel] + bd, pc.counts[sel]
        sw, ss = float(ws.sum()), float((ws * res * res).sum())
    if up_c is not None and bn @ up_c < cos_tilt:
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, "refit plane not horizontal"), none
    rms = math.sqrt(ss / sw)
    extent = 2.0 * math.sqrt(max(float(lam[1]), 0.0))
    quality = (
        max(0.0, 1.0 - rms / config.distance_threshold_m)
        * min(1.0, k / (2.0 * config.min_inliers))
        * min(1.0, extent / config.min_extent_m)
    )
    if quality < config.min_quality:
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, f"quality {quality:.2f}"), none
    plane = PlaneEstimate(FrameStatus.OK, bn.copy(), bd, k, k / m, quality, rms, "")
    return plane, sel
