"""Settings of a processing run (the ``pipeline`` section of :class:`vdga.config.VdgaConfig`)."""

from __future__ import annotations

from dataclasses import dataclass

from vdga._errors import ConfigError
from vdga.conventions import MAX_ACCEL_BIAS_M_S2

__all__ = ["PipelineConfig"]


@dataclass(frozen=True)
class PipelineConfig:
    """How ``vdga process`` runs (what is computed comes from the other sections).

    Attributes
    ----------
    train_fraction : float
        Without ``--gait-model`` but with an FSR, a phase model is trained on this leading
        share of the walk's labelled IMU samples and evaluated on the rest (the honest
        protocol within one walk: contiguous blocks, never a random sample split).
    train_gap_s : float
        Seconds left out between the training block and the test block, so that no stride
        sits in both.
    min_train_strides : int
        Fewer labelled strides than this in the training block: no self-trained model.
    figures : bool
        Write ``figures/*.png`` (the dissertation's Figures 26-29 for this recording).
    rrd : bool
        Write ``recording.rrd`` (``--no-rrd`` turns it off).
    viz_frame_rate_hz : float
        The 3-D views of ``recording.rrd`` (camera pose, plane patch, depth image, cloud) are
        logged at most this often, in sensor time; 0 logs every frame. The time series
        (IMU, FSR, phase, inclination, height) are always complete. Every Rerun log costs
        0.3-1.7 ms here and a 224x171 depth image is 150 kB, so logging all 45 frames/s would
        cost more than the ground estimate and write 4 GB per 10 minutes.
    tilt_correction : {"none", "centred", "causal"}
        Remove the IMU fusion's slowly varying tilt (inclination) bias from the world normals
        with :class:`vdga.geometry.TiltBiasCorrector`, fitted on the recording's IMU series:
        ``centred`` (the whole walk, offline), ``causal`` (trailing windows, what a live
        system could do) or ``none`` (the dissertation's raw world frame, whose ~3 deg bias
        is what its Table 4 shows). Default ``centred``: it cuts the world-normal error 4-6x
        on simulated walks (docs/ground.md) and recordings are processed offline.
    orientation_smoothing : bool
        With ``tilt_correction: centred``, also smooth the tilt-corrected orientation with
        :class:`vdga.geometry.GyroOrientationSmoother` (centred 20 s window, constant gyro
        bias fitted): on simulated walks it brings the world-normal p95 from 1.6-2.3 deg to
        0.65-1.3 deg. It assumes a gyro bias that is constant over the recording.
    accel_bias_m_s2 : tuple of 3 floats or None
        The IMU's accelerometer bias in S, m/s^2, when known (``vdga process --accel-bias
        FILE`` reads it from ``vdga calibrate-accel``'s file). The tilt correction then holds
        it fixed instead of estimating it from the walk: on a straight walk a walk cannot tell
        the bias from a tilt of the floor, which leaves about |b| / g of world-frame error
        (docs/ground.md). None: estimated from the walk (turns make it observable).
    truth_metrics : bool
        When the recording carries the simulator's ``/truth/...`` topics, compare the ground
        plane, the heel strikes and the phase labels with them (summary.json ``vs_truth``).
        Reading the truth is an extra pass over the recording.
    phase_bins : int
        Bins of the gait cycle in the across-the-cycle figures (Figures 26-28).
    gap_factor : float
        An interval between consecutive messages of a stream longer than ``gap_factor``
        times the stream's median interval counts as a gap in ``summary.json``.
    progress_every_s : float
        Seconds between progress reports (the terminal's progress bar).
    segment_s : float
        After the depth pass, the whole-walk stages (tilt correction, gait, metrics) work on
        consecutive time segments of at most about this length, seconds, reading the pass's
        series back from files, so that memory does not grow with the recording
        (docs/pipeline.md "Memory"). A recording up to this long is one segment (every
        stage sees the whole walk). On a longer one the tilt fit and the smoother run per
        segment (each with its own accelerometer-bias estimate), and the self-trained phase
        model trains on the first segment and is tested on the rest of the walk.
    segment_margin_s : float
        Seconds of data read on either side of a segment, so that the filters (which reach
        ~20 s) and the gait features see the same samples as on the whole walk.
    """

    train_fraction: float = 0.6
    train_gap_s: float = 2.0
    min_train_strides: int = 5
    figures: bool = True
    rrd: bool = True
    viz_frame_rate_hz: float = 5.0
    tilt_correction: str = "centred"
    orientation_smoothing: bool = True
    accel_bias_m_s2: tuple[float, float, float] | None = None
    truth_metrics: bool = True
    phase_bins: int = 50
    gap_factor: float = 2.0
    progress_every_s: float = 0.2
    segment_s: float = 900.0
    segment_margin_s: float = 60.0

    def __post_init__(self) -> None:
        if not 0.0 < self.train_fraction < 1.0:
            raise ConfigError(f"train_fraction must lie in (0, 1), got {self.train_fraction}")
        if self.train_gap_s < 0:
            raise ConfigError(f"train_gap_s must be >= 0 seconds, got {self.train_gap_s}")
        if self.min_train_strides < 1:
            raise ConfigError(f"min_train_strides must be >= 1, got {self.min_train_strides}")
        if not self.viz_frame_rate_hz >= 0:
            raise ConfigError(f"viz_frame_rate_hz must be >= 0, got {self.viz_frame_rate_hz}")
        if self.phase_bins < 4:
            raise ConfigError(f"phase_bins must be >= 4, got {self.phase_bins}")
        if self.tilt_correction not in ("none", "centred", "causal"):
            raise ConfigError(
                f"tilt_correction must be 'none', 'centred' or 'causal', got {self.tilt_correction!r}"
            )
        if self.accel_bias_m_s2 is not None:
            b = self.accel_bias_m_s2
            if len(b) != 3 or not all(abs(float(v)) <= MAX_ACCEL_BIAS_M_S2 for v in b):
                raise ConfigError(
                    f"accel_bias_m_s2 must be 3 numbers in m/s^2 (|b| <= {MAX_ACCEL_BIAS_M_S2:g}), got {b!r}"
                )
        if not self.gap_factor > 1.0:
            raise ConfigError(f"gap_factor must be > 1, got {self.gap_factor}")
        if not self.segment_s >= 10.0:
            raise ConfigError(f"segment_s must be >= 10 seconds, got {self.segment_s}")
        if not 0.0 <= self.segment_margin_s <= self.segment_s / 2:
            # A segment is at least half of segment_s long: a longer margin would reach past
            # its neighbour into a segment whose normals are already corrected.
            raise ConfigError(
                f"segment_margin_s must lie in [0, segment_s / 2], got {self.segment_margin_s}"
            )
        if not self.progress_every_s > 0:
            raise ConfigError(f"progress_every_s must be > 0, got {self.progress_every_s}")
