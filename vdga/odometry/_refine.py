"""Point-to-plane refinement with the IMU rotation as a prior (Gauss-Newton, 6 DoF)."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

__all__ = ["refine_point_to_plane"]


def refine_point_to_plane(
    map_w: np.ndarray,
    frame_c: np.ndarray,
    normals_c: np.ndarray,
    T_world_cam: np.ndarray,
    R_world_cam_prior: np.ndarray | None,
    *,
    max_distance_m: float,
    point_sigma_m: float,
    rotation_sigma_rad: float,
    iterations: int,
) -> np.ndarray:
    """Refine ``T_world_cam`` so that map points lie on the frame's surfaces.

    Residuals: for each map point ``p`` (W) moved into C, ``q = T_cam_world p``, its nearest
    frame point ``f`` (within ``max_distance_m``) with normal ``n`` gives ``n . (q - f)``
    (point-to-plane: no pull along a plane, unlike point-to-point ICP). A Cauchy weight
    with scale ``point_sigma_m`` down-weights outliers (moving legs, the shoe). With a
    prior, ``Log(R_CW R_CW,prior^T) / rotation_sigma_rad`` is added: on a flat floor the
    rotation about the floor normal is unobservable and the IMU keeps it.

    Parameters
    ----------
    map_w : ndarray, shape (M, 3)
        Local map points, frame W, metres.
    frame_c : ndarray, shape (N, 3)
        Frame points, frame C, metres.
    normals_c : ndarray, shape (N, 3)
        Unit normals of ``frame_c`` (sign irrelevant), frame C.
    T_world_cam : ndarray, shape (4, 4)
        Initial pose.
    R_world_cam_prior : ndarray, shape (3, 3) or None
        IMU rotation ``R_WC``.
    max_distance_m, point_sigma_m, rotation_sigma_rad : float
        Correspondence gate, residual scale and prior standard deviation.
    iterations : int
        Gauss-Newton iterations (correspondences found again in each).

    Returns
    -------
    ndarray, shape (4, 4)
        Refined ``T_world_cam``.
    """
    X = np.linalg.inv(T_world_cam)  # T_cam_world, updated on the left: X <- Exp(xi) X
    tree = cKDTree(frame_c)
    R0_cw = None if R_world_cam_prior is None else np.asarray(R_world_cam_prior).T
    w_prior = 0.0 if R0_cw is None else (point_sigma_m / rotation_sigma_rad) ** 2
    for _ in range(iterations):
        q = map_w @ X[:3, :3].T + X[:3, 3]
        d, j = tree.query(q, distance_upper_bound=max_distance_m)
        ok = np.isfinite(d)
        if np.count_nonzero(ok) < 6:
            break
        q, f, n = q[ok], frame_c[j[ok]], normals_c[j[ok]]
        r = np.einsum("ij,ij->i", n, q - f)
        J = np.hstack([np.cross(q, n), n])  # d r / d (omega, v), left perturbation in C
        w = 1.0 / (1.0 + (r / point_sigma_m) ** 2)  # Cauchy
        H = (J * w[:, None]).T @ J
        g = (J * w[:, None]).T @ r
        if R0_cw is not None:
            e = Rotation.from_matrix(X[:3, :3] @ R0_cw.T).as_rotvec()
            H[:3, :3] += w_prior * np.eye(3)
            g[:3] += w_prior * e
        try:
            xi = -np.linalg.solve(H, g)
        except np.linalg.LinAlgError:
            break
        dX = np.eye(4)
        dX[:3, :3] = Rotation.from_rotvec(xi[:3]).as_matrix()
        dX[:3, 3] = xi[3:]
        X = dX @ X
        if np.linalg.norm(xi) < 1e-6:
            break
    return np.linalg.inv(X)
