"""The plane result and its conversion to the world frame (DESIGN.md, "Ground plane output")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from vdga._errors import InputError
from vdga.conventions import FrameStatus

__all__ = ["PlaneEstimate", "inclinations_deg", "plane_to_world"]


@dataclass(frozen=True)
class PlaneEstimate:
    """The ground plane of one depth frame, camera frame C.

    On the plane ``normal_c . x + height_m = 0`` (x in C, metres); ``normal_c`` is a unit
    vector pointing from the ground toward the camera and ``height_m >= 0`` is the camera's
    perpendicular distance to the plane.

    Attributes
    ----------
    status : str
        :class:`vdga.conventions.FrameStatus` value: ``ok``, ``no_plane`` or
        ``invalid_frame``. Only ``ok`` planes carry numbers; the others have NaN.
    normal_c : ndarray, shape (3,)
        Unit normal in C.
    height_m : float
        Camera height above the plane, metres.
    inliers : int
        Inlier voxels.
    inlier_ratio : float
        Inlier voxels / voxels inside the crop.
    quality : float
        0..1: (1 - RMS residual / distance threshold) x support (inliers / (2 min_inliers),
        capped at 1) x extent (in-plane spread / min_extent_m, capped at 1).
    rms_m : float
        Count-weighted RMS distance of the inlier voxel centroids to the plane, metres.
    reason : str
        Why the status is not ``ok`` (empty when it is).
    """

    status: str
    normal_c: np.ndarray
    height_m: float
    inliers: int = 0
    inlier_ratio: float = 0.0
    quality: float = 0.0
    rms_m: float = float("nan")
    reason: str = ""

    @classmethod
    def failed(cls, status: str, reason: str, inlier_ratio: float = 0.0) -> PlaneEstimate:
        """A plane-less result (``no_plane`` or ``invalid_frame``) with NaN numbers."""
        return cls(
            status, np.full(3, np.nan), float("nan"), 0, inlier_ratio, 0.0, float("nan"), reason
        )

    @property
    def ok(self) -> bool:
        return self.status == FrameStatus.OK


def plane_to_world(normal_c: np.ndarray, R_world_cam: Rotation) -> np.ndarray:
    """Rotate camera-frame plane normals into the world: ``n_W = R_WC n_C``.

    The camera height is unchanged by the rotation (the camera is the origin of both).

    Parameters
    ----------
    normal_c : ndarray, shape (3,) or (N, 3)
        Unit normals in C (NaN rows stay NaN).
    R_world_cam : scipy.spatial.transform.Rotation
        ``R_WC`` (one, or N matching the normals), e.g. from
        :func:`vdga.geometry.camera_orientation`.

    Returns
    -------
    ndarray, shape like ``normal_c``
        Normals in W (ENU).
    """
    n = np.asarray(normal_c, dtype=np.float64)
    if n.shape[-1:] != (3,) or n.ndim > 2:
        raise InputError(f"normal_c must have shape (3,) or (N, 3), got {n.shape}")
    return R_world_cam.apply(n)


def inclinations_deg(normal_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ground inclinations about world x and y (dissertation Table 4), degrees.

    About x: ``atan2(-n_y, n_z)``; about y: ``atan2(n_x, n_z)`` (DESIGN.md).

    Parameters
    ----------
    normal_w : ndarray, shape (3,) or (N, 3)
        Up normals in W.

    Returns
    -------
    incl_x_deg, incl_y_deg : ndarray, shape () or (N,)
    """
    n = np.asarray(normal_w, dtype=np.float64)
    if n.shape[-1:] != (3,):
        raise InputError(f"normal_w must have shape (..., 3), got {n.shape}")
    return (
        np.degrees(np.arctan2(-n[..., 1], n[..., 2])),
        np.degrees(np.arctan2(n[..., 0], n[..., 2])),
    )
