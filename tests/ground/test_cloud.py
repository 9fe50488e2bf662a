"""Voxel cloud internals against straightforward references (numpy eigh, csr_matrix, loops)."""

from __future__ import annotations

import numpy as np

from tests.ground._scenes import PICO, frame
from vdga.ground import GroundConfig, NormalRansacGround, _cloud
from vdga.ground._synthetic import Box, Scene, camera_looking_down


def test_smallest_eigvec_matches_eigh():
    rng = np.random.default_rng(0)
    V = np.linalg.qr(rng.standard_normal((500, 3, 3)))[0]
    lam = np.sort(rng.uniform(1e-7, 1e-3, (500, 3)), axis=1)
    A = np.einsum("kij,kj,klj->kil", V, lam, V)
    a = [A[:, i, j].copy() for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]
    got_l, got_v = _cloud.smallest_eigvec_sym3(*a)
    w, v = np.linalg.eigh(A)
    np.testing.assert_allclose(got_l, w[:, 0], rtol=1e-6, atol=1e-12)
    cos = np.abs(np.einsum("ij,ij->i", got_v, v[:, :, 0]))
    assert np.all(cos > 1 - 1e-8)
    # Degenerate (all-zero) matrices give NaN, not an arbitrary vector.
    assert np.all(np.isnan(_cloud.smallest_eigvec_sym3(*[np.zeros(3)] * 6)[1]))


def test_voxels_and_neighbourhood_normals_match_a_direct_computation(monkeypatch):
    T = camera_looking_down(0.4, 45.0)
    z, *_ = frame(PICO, T, Scene(boxes=(Box((-0.1, 0.3, 0.0), (0.1, 0.5, 0.1)),)))
    cfg = GroundConfig(method="voxel")
    est = NormalRansacGround(config=cfg, random_state=0)
    grid = est._grid(PICO, cfg)
    cloud = _cloud.voxelize(z, 1.0, grid, cfg)
    # Voxels: the centroid of the (strided, cropped) points falling into each cell.
    s = grid.stride
    pts = PICO.backproject(z)[::s, ::s].reshape(-1, 3).astype(np.float64)
    pts = pts[(pts[:, 2] > cfg.min_depth_m) & (pts[:, 2] <= cfg.crop_m)]
    cell = np.floor(pts / cfg.voxel_m).astype(np.int64)
    _, inv, counts = np.unique(cell, axis=0, return_inverse=True, return_counts=True)
    cen = np.stack([np.bincount(inv, pts[:, j]) for j in range(3)], 1) / counts[:, None]
    order = np.lexsort(cen.T)
    got = cloud.centroids[np.lexsort(cloud.centroids.T)]
    np.testing.assert_allclose(got, cen[order], atol=1e-6)
    # Normals: eigenvector of the covariance of the centroids in the 27-neighbourhood.
    ijk = np.floor(cloud.centroids / cfg.voxel_m).astype(np.int64)
    for i in np.random.default_rng(1).choice(len(ijk), 40, replace=False):
        nb = np.all(np.abs(ijk - ijk[i]) <= 1, axis=1)
        if nb.sum() < 3:
            continue
        w, v = np.linalg.eigh(np.cov(cloud.centroids[nb].T, bias=True))
        assert abs(v[:, 0] @ cloud.normals[i]) > 1 - 1e-6
        assert abs(cloud.curvature[i] - w[0] / w.sum()) < 1e-6
    # The scipy-kernel fast path and the public csr_matrix path agree.
    monkeypatch.setattr(_cloud, "_csr_matvecs", None)
    slow = _cloud.voxelize(z, 1.0, grid, cfg)
    np.testing.assert_allclose(slow.normals, cloud.normals, atol=1e-12)
