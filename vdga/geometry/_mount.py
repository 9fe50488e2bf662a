"""Camera-IMU mount calibration and checkerboard target, as plain data (Kalibr formats in io)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from vdga._errors import InputError
from vdga.geometry._camera import PinholeCamera

if TYPE_CHECKING:  # scipy is imported where used: `import vdga` stays light for the CLI
    from scipy.spatial.transform import Rotation

__all__ = ["CheckerboardTarget", "MountCalibration"]


@dataclass(frozen=True)
class MountCalibration:
    """A camera-IMU mount: intrinsics, ``T_cam_imu`` and the time offset (Kalibr naming).

    Parameters
    ----------
    T_cam_imu : ndarray, shape (4, 4)
        Maps points from the IMU frame S into the camera frame C: ``p_C = T_cam_imu p_S``.
    timeshift_cam_imu_s : float
        Seconds: an instant stamped ``t_cam`` by the camera is ``t_cam + timeshift`` on the
        IMU clock.
    camera : PinholeCamera or None
        Intrinsics, when known.
    rostopic : str
        The depth/intensity topic the calibration belongs to.
    """

    T_cam_imu: np.ndarray = field(default_factory=lambda: np.eye(4))
    timeshift_cam_imu_s: float = 0.0
    camera: PinholeCamera | None = None
    rostopic: str = "/depth"

    def __post_init__(self) -> None:
        T = np.asarray(self.T_cam_imu, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise InputError(f"T_cam_imu must be a finite 4x4 matrix, got shape {T.shape}")
        R = T[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
            raise InputError("T_cam_imu's rotation is not a proper rotation matrix")
        if not np.allclose(T[3], [0, 0, 0, 1]):
            raise InputError("T_cam_imu's last row must be [0, 0, 0, 1]")
        if not np.isfinite(self.timeshift_cam_imu_s):
            raise InputError("timeshift_cam_imu must be finite")
        object.__setattr__(self, "T_cam_imu", T)

    @classmethod
    def from_rotation(
        cls,
        R_cam_imu: Rotation,
        p_cam_imu_m: np.ndarray | None = None,
        timeshift_cam_imu_s: float = 0.0,
        camera: PinholeCamera | None = None,
    ) -> MountCalibration:
        """From the rotation C<-S, the IMU origin in C (metres) and the time offset."""
        T = np.eye(4)
        T[:3, :3] = R_cam_imu.as_matrix()
        if p_cam_imu_m is not None:
            T[:3, 3] = p_cam_imu_m
        return cls(T, float(timeshift_cam_imu_s), camera)

    @property
    def R_cam_imu(self) -> Rotation:
        """Rotation mapping IMU-frame vectors into the camera frame."""
        from scipy.spatial.transform import Rotation

        return Rotation.from_matrix(self.T_cam_imu[:3, :3])

    @property
    def R_imu_cam(self) -> Rotation:
        return self.R_cam_imu.inv()

    @property
    def p_cam_imu_m(self) -> np.ndarray:
        """Position of the IMU origin in the camera frame, metres, shape (3,)."""
        return self.T_cam_imu[:3, 3].copy()

    @property
    def T_imu_cam(self) -> np.ndarray:
        return np.linalg.inv(self.T_cam_imu)


@dataclass(frozen=True)
class CheckerboardTarget:
    """A checkerboard, Kalibr ``target_type: checkerboard``: counts are internal corners.

    The board frame has its origin at the first internal corner, x along the columns, y along
    the rows, z into the board; corners lie at z = 0.
    """

    cols: int = 5
    rows: int = 6
    col_spacing_m: float = 0.03
    row_spacing_m: float = 0.03

    def __post_init__(self) -> None:
        if self.cols < 2 or self.rows < 2:
            raise InputError(f"a checkerboard needs at least 2x2 internal corners, got {self.cols}x{self.rows}")
        if not (self.col_spacing_m > 0 and self.row_spacing_m > 0):
            raise InputError("checkerboard spacings must be positive metres")
        if self.col_spacing_m > 1.0 or self.row_spacing_m > 1.0:
            raise InputError(
                f"checkerboard spacing {self.col_spacing_m} m looks like millimetres; give metres"
            )

    @property
    def pattern_size(self) -> tuple[int, int]:
        """(cols, rows) as OpenCV's ``findChessboardCorners`` takes it."""
        return (self.cols, self.rows)

    def corners_m(self) -> np.ndarray:
        """Internal corners in the board frame, shape (rows*cols, 3), metres, row-major."""
        j, i = np.meshgrid(np.arange(self.cols), np.arange(self.rows))
        return np.stack(
            [j.ravel() * self.col_spacing_m, i.ravel() * self.row_spacing_m, np.zeros(j.size)], axis=1
        )
