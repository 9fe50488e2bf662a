"""Entity paths, the timeline and the blueprint of vdga's Rerun recordings.

This is the one module that knows where things live in a ``.rrd``: the visualiser logs to these
paths, the blueprint lays them out, tests and tools read them back by these names.

Tree
----
``world`` is frame W (ENU, z up). ``world/camera`` carries the camera pose T_world_cam per depth
frame; below it ``world/camera/image`` is the pinhole (frame C, optical: x right, y down,
z forward) holding the depth and intensity images, and ``world/camera/cloud`` the downsampled
cloud in frame C. Time series live outside ``world`` so that the 3-D view does not pick them up.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the blueprint builder imports rerun itself, lazily
    import rerun.blueprint as rrb

__all__ = ["APPLICATION_ID", "SERIES_PATHS", "TIMELINE", "Paths", "blueprint"]

#: Rerun application id of every recording vdga writes (the viewer groups recordings by it).
APPLICATION_ID = "vdga"

#: The one timeline: sensor time, a timestamp of the messages' int64 nanosecond stamps.
TIMELINE = "sensor_time"


class Paths:
    """Entity paths (strings, no leading slash) of everything vdga logs."""

    WORLD = "world"
    CAMERA = "world/camera"  # Transform3D T_world_cam
    IMAGE = "world/camera/image"  # Pinhole, static
    DEPTH = "world/camera/image/depth"  # DepthImage, metres
    INTENSITY = "world/camera/image/intensity"  # Image, amplitude
    CLOUD = "world/camera/cloud"  # Points3D in frame C, inliers green
    PLANE = "world/ground/plane"  # Mesh3D patch in frame W
    MAP = "world/ground/map"  # Points3D ground map in frame W
    TRAJECTORY = "world/trajectory"  # LineStrips3D, one child per source (odometry, truth)

    GYRO = "imu/gyro_rad_s"  # Scalars x3, frame S
    ACCEL = "imu/accel_m_s2"  # Scalars x3, frame S
    ORIENTATION = "imu/orientation_deg"  # Scalars x3: roll, pitch, yaw of R_WS (xyz Euler)
    FSR = "fsr/voltage_v"  # Scalars
    HEEL_STRIKE = "fsr/heel_strike"  # SeriesPoints at heel-strike instants
    PHASE_REF = "gait/phase/reference"  # Scalars in [0, 1)
    PHASE_EST = "gait/phase/estimate"  # Scalars in [0, 1)
    PHASE_TRUE = "gait/phase/truth"  # Scalars in [0, 1), simulator recordings
    INCL_X = "ground/inclination_deg/x"  # Scalars, about world x
    INCL_Y = "ground/inclination_deg/y"  # Scalars, about world y
    HEIGHT = "ground/camera_height_m"  # Scalars

    @staticmethod
    def trajectory(name: str) -> str:
        """Path of one named trajectory (``odometry``, ``truth``...)."""
        return f"{Paths.TRAJECTORY}/{name}"


#: Time-series entities and the number of scalars per sample (for tools and tests).
SERIES_PATHS: dict[str, int] = {
    Paths.GYRO: 3,
    Paths.ACCEL: 3,
    Paths.ORIENTATION: 3,
    Paths.FSR: 1,
    Paths.PHASE_REF: 1,
    Paths.PHASE_EST: 1,
    Paths.PHASE_TRUE: 1,
    Paths.INCL_X: 1,
    Paths.INCL_Y: 1,
    Paths.HEIGHT: 1,
}


def blueprint() -> rrb.Blueprint:
    """The default layout: 3-D world and images on the left, time series on the right.

    Returns
    -------
    rerun.blueprint.Blueprint
        Sent with the recording (``default_blueprint``) so the viewer opens on this layout.
    """
    import rerun.blueprint as rrb

    def series(origin: str, name: str) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(origin=origin, name=name)

    left = rrb.Vertical(
        rrb.Spatial3DView(
            origin=Paths.WORLD,
            name="World (W, ENU)",
            # The images are shown in their own 2-D views; projecting the depth image into 3-D
            # as well would draw a second, denser cloud on top of the processed one.
            contents=["$origin/**", f"- {Paths.DEPTH}", f"- {Paths.INTENSITY}"],
            # Follow the camera: a walk spans metres, the cloud and plane patch under the
            # camera a metre; the trajectory stays visible around it.
            eye_controls=rrb.EyeControls3D(tracking_entity=Paths.CAMERA, eye_up=[0.0, 0.0, 1.0]),
        ),
        rrb.Horizontal(
            rrb.Spatial2DView(origin=Paths.DEPTH, name="Depth (m)"),
            rrb.Spatial2DView(origin=Paths.INTENSITY, name="Intensity"),
        ),
        row_shares=[3, 2],
    )
    right = rrb.Vertical(
        series("imu/gyro_rad_s", "Gyro (rad/s, S)"),
        series("imu/accel_m_s2", "Accel (m/s², S)"),
        series("fsr", "Heel FSR (V) + heel strikes"),
        series("gait/phase", "Gait phase"),
        series("ground/inclination_deg", "Ground inclination (deg, W)"),
        series(Paths.HEIGHT, "Camera height (m)"),
        rrb.TimeSeriesView(origin=Paths.ORIENTATION, name="IMU orientation (deg)", visible=False),
    )
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[3, 2]),
        rrb.TimePanel(timeline=TIMELINE, state="collapsed"),
        collapse_panels=True,
    )
