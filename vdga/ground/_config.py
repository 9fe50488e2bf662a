"""Configuration of the ground-plane estimator (dissertation 7.2.1 defaults)."""

from __future__ import annotations

from dataclasses import dataclass

from vdga._errors import ConfigError

__all__ = ["GroundConfig"]


@dataclass(frozen=True)
class GroundConfig:
    """Settings of :class:`vdga.ground.NormalRansacGround`; every number of the method is here.

    The first group are the dissertation's (7.2.1: PCL pipeline); the rest are this
    implementation's additions, with the values used for the measurements in ``docs/ground.md``.
    Two defaults differ from the dissertation on purpose (measured in ``docs/ground.md``):
    ``normal_radius_m`` (45 mm: the 27-neighbourhood of 30 mm voxels, instead of 100 mm) and
    ``distance_threshold_m`` (20 mm instead of 50 mm). With the dissertation's values the
    95th-percentile normal error on cluttered floors was 6.7 deg (a plane tilted across the
    floor and low box tops, both inside a 50 mm band) and 1.4 deg on stairs (smeared normals
    at step edges), against 0.15 and 0.64 deg with these. :meth:`dissertation` gives the
    dissertation's numbers exactly.

    Parameters
    ----------
    method : {"image", "voxel"}
        ``"image"`` (default): normals and RANSAC on patches of the organised depth image
        (box-filtered window moments, ``window_px``, ``patch_step``; ``voxel_m`` and
        ``normal_radius_m`` unused). ``"voxel"``: the dissertation's point-cloud chain
        (voxel grid of ``voxel_m``, neighbourhood normals); :meth:`dissertation` uses it.
    window_px : int
        ``"image"``: the normal window is ``window_px x window_px`` pixels of the image at
        the automatic stride (odd; ~75 mm wide at 1 m with the defaults, like the voxel
        27-neighbourhood); a ``pixel_stride`` override keeps its size in full-image pixels.
    patch_step : int
        ``"image"``: a patch (RANSAC point with a normal) every ``patch_step``-th pixel at
        the automatic stride in both directions (scaled like ``window_px``).
    min_window_fraction : float
        ``"image"``: a patch needs at least this fraction of its window valid.
    crop_m : float
        Keep points whose z-depth (distance along the optical axis, frame C) is at most this,
        metres. The dissertation: "discard points more than one meter in front of the camera"
        (PCL pass-through on z); applied on the depth image before back-projection.
    voxel_m : float
        Edge of the voxel grid cells, metres; one point (the centroid) per occupied cell.
    normal_radius_m : float
        Half-width of the neighbourhood whose voxel centroids give each voxel's normal, metres.
        The neighbourhood is the 3 x 3 x 3 block of cells of ``f`` voxels around the voxel's
        cell, ``f = max(1, round(normal_radius_m / (1.5 voxel_m)))``, i.e. a cube of half-width
        ``1.5 f voxel_m`` instead of PCL's sphere: the default (f = 1) is the voxel's own
        27-neighbourhood, 45 mm; the dissertation's 100 mm gives f = 2 (90 mm).
    distance_threshold_m : float
        Inliers lie within this distance of the plane, metres (dissertation: 50 mm).
    normal_angle_threshold_deg : float
        ``inlier_rule="and"``: inliers' normals are within this angle of the plane's (either
        sign). The dissertation does not give its value.
    inlier_rule : {"and", "pcl"}
        ``"and"``: distance AND normal-angle thresholds. ``"pcl"``: PCL's
        SACMODEL_NORMAL_PLANE rule ``w * angle_rad + (1 - w) * distance < distance_threshold``
        with ``w = normal_distance_weight * (1 - curvature)``.
    normal_distance_weight : float
        ``w`` of the ``"pcl"`` rule (PCL's ``setNormalDistanceWeight``; 0.1 is its usual value).
    max_iterations : int
        Number of 3-point hypotheses, all evaluated at once (one matrix).
    sample_normal_angle_deg : float
        A 3-point hypothesis is kept only if its three voxels' normals are within this angle
        of its plane (rejects planes spanned across parallel surfaces, e.g. two treads).
    normal_hypotheses : int
        Extra 1-point hypotheses (a voxel's centroid and normal), also in the same batch.
    score_subset : int
        Hypotheses are scored on at most this many random voxels (all voxels when fewer); the
        best one is then refined on every voxel.
    refit_iterations : int
        Least-squares (total least squares, count-weighted voxel centroids) refits on the
        inliers, each followed by a new inlier selection.
    refit_distance_threshold_m : float
        Distance threshold of the inlier selections after each refit, metres (tighter than
        ``distance_threshold_m``, so the refit does not lean toward the feet of risers and
        boxes that lie within 50 mm of the floor). Default 8 mm with 2 refits: at the foot
        of a ramp both surfaces lie inside the 20 mm band and one refit blends them (2-4 deg
        off); the tighter second selection falls onto one of them (camera-frame p95 on 60 s
        ramp:6 walks 1.31-1.48 -> 0.76-0.93 deg; level, clutter, stairs unchanged; +0.05
        ms/frame). Voxel centroids scatter ~1 mm on a floor, so 8 mm keeps every inlier.
    kink_angle_deg : float
        After the refits the inliers are split across their longest in-plane axis; when the
        two halves' planes differ by more than this (the foot of a ramp, both surfaces inside
        the band) the half nearer the camera wins. 0 disables.
    kink_min_rms_m : float
        The kink split is tried only when the inliers' RMS distance to the plane exceeds
        this, metres (flat floors' voxel centroids: ~1 mm; a plane across a 6 deg kink: 3-6 mm).
    min_inliers : int
        Fewer inlier voxels than this -> ``no_plane``.
    min_quality : float
        A plane whose quality score (0..1) is below this -> ``no_plane``.
    min_extent_m : float
        In-plane extent (2 x the RMS spread along the plane's shorter in-plane axis) at which
        the extent factor of the quality saturates, metres.
    min_depth_m : float
        Depths at or below this are invalid pixels (metres).
    min_valid_fraction : float
        Frames with a smaller fraction of valid (finite, positive) pixels are ``invalid_frame``.
    max_pixels : int
        Frames with more pixels are ``invalid_frame`` (protects the real-time loop).
    depth_units_per_m : float
        Integer depth images are divided by this (1000: 16UC1 millimetres; TUM uses 5000).
    pixel_stride : int
        Use every ``pixel_stride``-th pixel in both directions; 0 = automatic: the largest
        stride that still leaves ``samples_per_voxel`` pixels across a voxel at ``crop_m``.
    samples_per_voxel : float
        See ``pixel_stride``.
    gravity_max_tilt_deg : float
        With a gravity prior, planes whose up normal is further than this from the up
        direction are rejected.
    seed_previous : bool
        Add the previous frame's plane to the hypotheses (the estimator is stateful).
    prefer_lowest : bool
        Among hypotheses parallel to the best one (within ``normal_angle_threshold_deg``)
        scoring at least ``lowest_min_score_ratio`` of it, take the lowest (largest height):
        the floor rather than a table top, for room-mounted cameras. Off for the shank camera
        (going down stairs the lowest tread is not the one under the foot).
    lowest_min_score_ratio : float
        See ``prefer_lowest``.
    largest_cluster : bool
        Keep only the largest 26-connected group of inlier voxels (one stair tread, not
        coplanar pieces far apart).
    """

    method: str = "image"
    window_px: int = 5
    patch_step: int = 3
    min_window_fraction: float = 0.5
    crop_m: float = 1.0
    voxel_m: float = 0.03
    normal_radius_m: float = 0.045
    distance_threshold_m: float = 0.02
    normal_angle_threshold_deg: float = 20.0
    inlier_rule: str = "and"
    normal_distance_weight: float = 0.1
    max_iterations: int = 32
    sample_normal_angle_deg: float = 5.0
    normal_hypotheses: int = 32
    score_subset: int = 256
    refit_iterations: int = 2
    refit_distance_threshold_m: float = 0.008
    refit_max_curvature: float = 1.0
    kink_angle_deg: float = 2.0
    kink_min_rms_m: float = 0.002
    min_inliers: int = 25
    min_quality: float = 0.25
    min_extent_m: float = 0.15
    min_depth_m: float = 0.05
    min_valid_fraction: float = 0.01
    max_pixels: int = 4_194_304
    depth_units_per_m: float = 1000.0
    pixel_stride: int = 0
    samples_per_voxel: float = 2.0
    gravity_max_tilt_deg: float = 30.0
    seed_previous: bool = True
    largest_cluster: bool = False
    prefer_lowest: bool = False
    lowest_min_score_ratio: float = 0.3

    @classmethod
    def dissertation(cls, **overrides) -> GroundConfig:
        """The dissertation's numbers (1 m crop, 30 mm voxels, 100 mm normals, 50 mm band)."""
        values = {
            "crop_m": 1.0, "voxel_m": 0.03, "normal_radius_m": 0.1,
            "distance_threshold_m": 0.05, "refit_distance_threshold_m": 0.05,
            "method": "voxel",
        }  # fmt: skip
        values.update(overrides)
        return cls(**values)

    def __post_init__(self) -> None:
        positive = (
            "crop_m", "voxel_m", "normal_radius_m", "distance_threshold_m",
            "normal_angle_threshold_deg", "sample_normal_angle_deg", "min_extent_m", "refit_distance_threshold_m", "depth_units_per_m",
            "samples_per_voxel", "gravity_max_tilt_deg",
        )  # fmt: skip
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and v > 0 and v < float("inf")):
                raise ConfigError(f"ground.{name} must be a positive finite number, got {v!r}")
        if self.method not in ("image", "voxel"):
            raise ConfigError(f"ground.method must be 'image' or 'voxel', got {self.method!r}")
        w = self.window_px
        if not isinstance(w, int) or isinstance(w, bool) or w < 3 or w % 2 == 0:
            raise ConfigError(f"ground.window_px must be an odd integer >= 3, got {w!r}")
        if not 0.0 < self.min_window_fraction <= 1.0:
            raise ConfigError("ground.min_window_fraction must be in (0, 1]")
        if self.inlier_rule not in ("and", "pcl"):
            raise ConfigError(
                f"ground.inlier_rule must be 'and' or 'pcl', got {self.inlier_rule!r}"
            )
        if not 0.0 <= self.normal_distance_weight <= 1.0:
            raise ConfigError("ground.normal_distance_weight must be in [0, 1]")
        if self.normal_angle_threshold_deg > 90:
            raise ConfigError("ground.normal_angle_threshold_deg must be at most 90")
        ints = {
            "max_iterations": 0, "normal_hypotheses": 0, "score_subset": 16,
            "refit_iterations": 0, "min_inliers": 3, "max_pixels": 1, "pixel_stride": 0,
            "patch_step": 1,
        }  # fmt: skip
        for name, lo in ints.items():
            v = getattr(self, name)
            if not isinstance(v, int) or isinstance(v, bool) or v < lo:
                raise ConfigError(f"ground.{name} must be an integer >= {lo}, got {v!r}")
        if self.max_iterations + self.normal_hypotheses < 1:
            raise ConfigError(
                "ground needs at least one hypothesis (max_iterations + normal_hypotheses)"
            )
        if not 0.0 <= self.kink_min_rms_m < 1.0:
            raise ConfigError("ground.kink_min_rms_m must be in [0, 1) m")
        if not 0.0 <= self.kink_angle_deg < 90.0:
            raise ConfigError("ground.kink_angle_deg must be in [0, 90)")
        if not 0.0 < self.lowest_min_score_ratio <= 1.0:
            raise ConfigError("ground.lowest_min_score_ratio must be in (0, 1]")
        if not 0.0 <= self.min_quality <= 1.0 or not 0.0 <= self.min_valid_fraction <= 1.0:
            raise ConfigError("ground.min_quality and ground.min_valid_fraction must be in [0, 1]")
        if not 0.0 <= self.min_depth_m < self.crop_m:
            raise ConfigError("ground.min_depth_m must be in [0, crop_m)")
        if self.crop_m / self.voxel_m > 2000:
            raise ConfigError("ground.crop_m / ground.voxel_m must be at most 2000 (grid size)")
