"""Normal-constrained RANSAC on voxel centroids, all hypotheses scored in one matrix."""

from __future__ import annotations

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from vdga.conventions import FrameStatus
from vdga.ground._cloud import VoxelCloud, VoxelGrid
from vdga.ground._config import GroundConfig
from vdga.ground._plane import PlaneEstimate

__all__ = ["fit_plane"]

# Cyclic component orders: (u x v)_i = u_{i+1} v_{i+2} - u_{i+2} v_{i+1}.
_CYC1 = np.array([1, 2, 0])
_CYC2 = np.array([2, 0, 1])
# Upper triangle (00, 01, 02, 11, 12, 22) of a symmetric 3x3 matrix and its full layout.
_I6 = np.array([0, 0, 0, 1, 1, 2])
_J6 = np.array([0, 1, 2, 1, 2, 2])
_SYM = np.array([[0, 1, 2], [1, 3, 4], [2, 4, 5]])


def _orient(n: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Flip planes ``n . x + d = 0`` so that ``d >= 0`` (normal toward the camera)."""
    sign = np.where(d < 0, -1.0, 1.0)
    return n * sign[:, None], d * sign


def _hypotheses(P, N, rng, config: GroundConfig, prev):
    """3-point and 1-point plane hypotheses, shape (H, 3) normals and (H,) offsets.

    A 3-point sample is kept only when the normals of its three voxels agree with the
    plane through them within ``sample_normal_angle_deg``: three points taken from two
    parallel surfaces (floor and a low box top, two stair treads) span a tilted plane whose
    voxels' normals do not agree with it, which the 20 degree inlier test alone lets through.
    """
    m = P.shape[0]
    ns, ds = [], []
    if config.max_iterations:
        idx = rng.integers(0, m, size=(config.max_iterations, 3))
        a, b, c = P[idx[:, 0]], P[idx[:, 1]], P[idx[:, 2]]
        u, v = b - a, c - a
        # Cross product by columns (np.cross costs more in overhead than the arithmetic).
        n = u[:, _CYC1] * v[:, _CYC2] - u[:, _CYC2] * v[:, _CYC1]
        nrm = np.sqrt((n * n).sum(axis=1))
        with np.errstate(invalid="ignore", divide="ignore"):
            n = n / nrm[:, None]
            # |cos| between each sample voxel's normal and the plane's, shape (H, 3).
            cs = np.abs(np.einsum("hkc,hc->hk", N[idx], n))
        good = (nrm > 1e-9) & np.all(
            cs >= np.cos(np.radians(config.sample_normal_angle_deg)), axis=1
        )
        n = n[good]
        ns.append(n)
        ds.append(-np.einsum("ij,ij->i", n, a[good]))
    if config.normal_hypotheses:
        j = rng.integers(0, m, size=config.normal_hypotheses)
        n = N[j]
        good = np.isfinite(n[:, 0])
        ns.append(n[good])
        ds.append(-np.einsum("ij,ij->i", n[good], P[j[good]]))
    if prev is not None:
        ns.append(prev[0][None, :])
        ds.append(np.array([prev[1]]))
    return _orient(np.concatenate(ns), np.concatenate(ds))


def _inliers(P, N, curv, n, d, config: GroundConfig, cos_thr: float, thr: float | None = None):
    """Inlier masks and signed distances of points for planes, shapes (H, M)."""
    thr = config.distance_threshold_m if thr is None else thr
    dist = n @ P.T + d[:, None]
    adist = np.abs(dist)
    cosang = np.abs(n @ N.T)  # NaN normals compare False below
    if config.inlier_rule == "and":
        inl = (adist < thr) & (cosang >= cos_thr)
    else:
        ang = np.arccos(np.clip(np.nan_to_num(cosang, nan=0.0), 0.0, 1.0))
        w = config.normal_distance_weight * (1.0 - curv)
        inl = np.abs(w * ang + (1.0 - w) * adist) < thr
    return inl, dist


def _refit(P, w, full: bool = False):
    """Weighted total-least-squares plane of points P (K, 3) with weights w (K,).

    Returns ``(n, d, eigenvalues)`` (and the mean and eigenvectors with ``full``).
    """
    sw = w.sum()
    mean = (w @ P) / sw
    Q = P - mean
    C = (Q * w[:, None]).T @ Q / sw
    lam, vec = np.linalg.eigh(C)
    n = vec[:, 0]
    d = -float(n @ mean)
    if d < 0:
        n, d = -n, -d
    if full:
        return n, d, lam, mean, vec
    return n, d, lam


def _planes_of_groups(Ps, W):
    """Weighted TLS planes of several weightings W (G, K) of points Ps (K, 3) at once."""
    sw = W.sum(axis=1)
    mean = (W @ Ps) / sw[:, None]
    S2 = (W @ (Ps[:, _I6] * Ps[:, _J6])) / sw[:, None] - mean[:, _I6] * mean[:, _J6]  # (G, 6)
    _, vec = np.linalg.eigh(S2[:, _SYM])
    return vec[:, :, 0], mean


def _unbend(P, w, sel, config: GroundConfig, vec_in):
    """Split the inliers across each in-plane axis; if the two halves' planes differ by more
    than ``kink_angle_deg`` (a ramp's foot, both surfaces inside the band), return the plane
    of the half nearer the camera (of the more bent split), else None.

    ``vec_in`` (3, 3): eigenvectors of the inliers' covariance (columns, ascending).
    """
    idx = np.flatnonzero(sel)
    if idx.size < 2 * max(3, config.min_inliers // 2):
        return None
    Ps, ws = P[idx], w[idx]
    mean = (ws @ Ps) / ws.sum()
    u = (Ps - mean) @ vec_in[:, 1:]  # (K, 2) in-plane coordinates
    side = u > 0
    if side.sum(axis=0).min() < 3 or (~side).sum(axis=0).min() < 3:
        return None
    # Four halves (axis 1 +/-, axis 2 +/-), all fitted in one batch.
    W = np.stack([side[:, 0], ~side[:, 0], side[:, 1], ~side[:, 1]]) * ws
    n, m = _planes_of_groups(Ps, W)
    cos = np.abs(np.einsum("ij,ij->i", n[0::2], n[1::2]))  # per axis
    a = int(np.argmin(cos))
    if cos[a] >= np.cos(np.radians(config.kink_angle_deg)):
        return None
    i, j = 2 * a, 2 * a + 1
    k = i if np.linalg.norm(m[i]) < np.linalg.norm(m[j]) else j
    nk = n[k]
    dk = -float(nk @ m[k])
    return (nk, dk) if dk >= 0 else (-nk, -dk)


def _largest_cluster(keys: np.ndarray, sel: np.ndarray, grid: VoxelGrid) -> np.ndarray:
    """Mask (over ``sel``'s True entries' voxels) of the largest 26-connected group."""
    idx = np.flatnonzero(sel)
    k = idx.size
    if k < 2:
        return sel
    lut = grid.vlut
    kk = keys[idx]
    lut[kk] = np.arange(k, dtype=np.int32)
    # Offsets of half the 26-neighbourhood (the graph is undirected); keys are interior
    # (the grid has a one-voxel border), so the look-ups stay in range.
    half = grid.voffsets[grid.voffsets > 0]
    nb = lut[kk[None, :] + half[:, None]]  # (13, K)
    lut[kk] = -1
    rows = np.broadcast_to(np.arange(k), nb.shape)
    ok = nb >= 0
    g = coo_matrix((np.ones(int(ok.sum())), (rows[ok], nb[ok])), shape=(k, k))
    ncomp, labels = connected_components(g, directed=False)
    if ncomp == 1:
        return sel
    big = np.argmax(np.bincount(labels))
    out = np.zeros_like(sel)
    out[idx[labels == big]] = True
    return out


def fit_plane(
    cloud: VoxelCloud,
    grid: VoxelGrid,
    config: GroundConfig,
    rng: np.random.Generator,
    up_c: np.ndarray | None = None,
    prev: tuple[np.ndarray, float] | None = None,
) -> tuple[PlaneEstimate, np.ndarray]:
    """RANSAC + least-squares refit on one frame's voxel cloud.

    Parameters
    ----------
    cloud : VoxelCloud
        Voxel centroids and normals, frame C.
    grid : VoxelGrid
        Its grid (for the connectivity of inliers).
    config : GroundConfig
        Thresholds.
    rng : numpy.random.Generator
        Sampling.
    up_c : ndarray, shape (3,), optional
        Unit up direction (minus gravity) in C: planes tilted from it by more than
        ``gravity_max_tilt_deg`` are rejected.
    prev : (ndarray (3,), float), optional
        Previous frame's plane ``(normal_c, height_m)``, added as a hypothesis.

    Returns
    -------
    plane : PlaneEstimate
    inlier_mask : ndarray, shape (M,), bool
        All False unless the plane is ``ok``.
    """
    m = cloud.keys.size
    none = np.zeros(m, dtype=bool)
    if m < max(3, config.min_inliers):
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, f"{m} voxels in the crop"), none
    P, N, curv = cloud.centroids, cloud.normals, cloud.curvature
    cos_thr = float(np.cos(np.radians(config.normal_angle_threshold_deg)))
    n, d = _hypotheses(P, N, rng, config, prev)
    if up_c is not None:
        keep = n @ up_c >= np.cos(np.radians(config.gravity_max_tilt_deg))
        n, d = n[keep], d[keep]
    if n.shape[0] == 0:
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, "no hypothesis near horizontal"), none
    # Score on a random subset of voxels (preemptive scoring) with MSAC's truncated cost:
    # maximise sum over inliers of (thr^2 - dist^2). float32 halves the matrices' traffic.
    if m > config.score_subset:
        sub = rng.choice(m, size=config.score_subset, replace=False)
        Ps, Ns, cs = P[sub], N[sub], curv[sub]
    else:
        Ps, Ns, cs = P, N, curv
    n32, d32 = n.astype(np.float32), d.astype(np.float32)
    inl, dist = _inliers(
        Ps.astype(np.float32), Ns.astype(np.float32), cs, n32, d32, config, cos_thr
    )
    thr2 = np.float32(config.distance_threshold_m**2)
    score = np.where(inl, thr2 - dist * dist, np.float32(0)).sum(axis=1)
    best = int(np.argmax(score))
    if score[best] <= 0:
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, "no hypothesis has inliers"), none
    if config.prefer_lowest:
        # A room camera sees tables and seats: among well-supported planes parallel to the
        # best one, take the lowest (farthest below the camera).
        par = np.abs(n @ n[best]) >= cos_thr
        good = par & (score >= config.lowest_min_score_ratio * score[best])
        best = int(np.flatnonzero(good)[np.argmax(d[good])])
    bn, bd = n[best], float(d[best])
    w = cloud.counts
    lam = None
    sel = _inliers(P, N, curv, bn[None, :], np.array([bd]), config, cos_thr)[0][0]
    # Refits use the tighter refit threshold: a 50 mm band still holds the foot of a riser
    # or the lowest centimetres of a box, which would tilt the least-squares plane.
    rthr = min(config.refit_distance_threshold_m, config.distance_threshold_m)
    # Voxels whose neighbourhood bends (edges of steps and boxes) do not enter the refits.
    flat = curv <= config.refit_max_curvature
    vec = None
    for _ in range(config.refit_iterations):
        if sel.sum() < 3:
            break
        bn, bd, lam, _, vec = _refit(P[sel], w[sel], full=True)
        sel = _inliers(P, N, curv, bn[None, :], np.array([bd]), config, cos_thr, rthr)[0][0]
        sel &= flat
    for _ in range(2 if config.kink_angle_deg > 0 else 0):
        # Up to twice: after one split the re-selected band still reaches across the kink.
        # Only bent-looking fits are split: a plane across a kink leaves residuals of
        # several mm, a flat floor's voxel centroids ~1 mm.
        if sel.sum() < 6:
            break
        res = P[sel] @ bn + bd
        ws = w[sel]
        if (ws * res * res).sum() < ws.sum() * config.kink_min_rms_m**2:
            break
        # In-plane axes of the last refit (its inliers differ from sel by a few voxels).
        vec_in = vec if vec is not None else _refit(P[sel], ws, full=True)[4]
        half = _unbend(P, w, sel, config, vec_in)
        if half is None:
            break
        sel = _inliers(P, N, curv, half[0][None, :], np.array([half[1]]), config, cos_thr, rthr)[0][
            0
        ]
        sel &= flat
        if sel.sum() < 3:
            break
        bn, bd, lam, _, vec = _refit(P[sel], w[sel], full=True)
        sel = _inliers(P, N, curv, bn[None, :], np.array([bd]), config, cos_thr, rthr)[0][0]
        sel &= flat
    if config.largest_cluster and sel.sum() >= 3:
        sel = _largest_cluster(cloud.keys, sel, grid)
        bn, bd, lam = _refit(P[sel], w[sel])
    k = int(sel.sum())
    ratio = k / m
    if k < config.min_inliers:
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, f"{k} inliers"), none
    if up_c is not None and bn @ up_c < np.cos(np.radians(config.gravity_max_tilt_deg)):
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, "refit plane not horizontal"), none
    if lam is None:
        lam = _refit(P[sel], w[sel])[2] if k >= 3 else np.zeros(3)
    res = P[sel] @ bn + bd
    ws = w[sel]
    rms = float(np.sqrt((ws * res * res).sum() / ws.sum()))
    extent = 2.0 * float(np.sqrt(max(lam[1], 0.0)))
    quality = (
        max(0.0, 1.0 - rms / config.distance_threshold_m)
        * min(1.0, k / (2.0 * config.min_inliers))
        * min(1.0, extent / config.min_extent_m)
    )
    if quality < config.min_quality:
        return PlaneEstimate.failed(FrameStatus.NO_PLANE, f"quality {quality:.2f}"), none
    plane = PlaneEstimate(FrameStatus.OK, bn.copy(), bd, k, ratio, quality, rms, "")
    return plane, sel
