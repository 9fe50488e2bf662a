"""Gait phase from the heel FSR, IMU and ground (dissertation 7.2.2, 7.4.2).

Heel strikes from the FSR voltage label the phase (0 at a strike, linear to the next); phase
models regress the phasor [cos 2 pi phi, sin 2 pi phi] from IMU (X_a) or IMU + ground (X_b)
predictors; a phase-locked loop tracks the phase and cadence causally, which also predicts
the next heel strike. Models are saved as JSON data. Evaluation follows the dissertation's
random-sample protocol (``thesis``) and a walk/block-wise ``honest`` one.
"""

from vdga.gait._config import GaitConfig, parse_fsr_threshold
from vdga.gait._evaluate import (
    PhaseErrors,
    evaluate_phase,
    evaluate_strike_prediction,
    evaluate_strike_timing,
    plot_phase_error_histogram,
    strike_prediction_errors,
    wrap_phase_error,
)
from vdga.gait._features import FeatureSpec, GroundSeries, build_features
from vdga.gait._heel_strike import BaseHeelStrikeDetector, HeelStrikeDetector, ImuHeelStrikeDetector
from vdga.gait._labels import PhaseLabels, label_phase
from vdga.gait._models import (
    MODEL_FORMAT_VERSION,
    BasePhaseRegressor,
    MlpPhasorRegressor,
    PhaseModel,
    PhasorRegressor,
    load_model,
    make_regressor,
    phase_to_phasor,
    phasor_to_phase,
    save_model,
)
from vdga.gait._online import OnlinePhaseEstimator
from vdga.gait._tracker import PhaseTracker, TrackerConfig, track_phase
from vdga.gait._trees import GbmPhasorRegressor
from vdga.gait._walks import (
    GaitWalk,
    ProtocolResult,
    fit_phase_model,
    label_walk,
    predict_rows,
    predict_walk,
    run_protocol,
    warn_if_rate_differs,
)

__all__ = [
    "MODEL_FORMAT_VERSION",
    "BaseHeelStrikeDetector",
    "BasePhaseRegressor",
    "FeatureSpec",
    "GaitConfig",
    "GaitWalk",
    "GbmPhasorRegressor",
    "GroundSeries",
    "HeelStrikeDetector",
    "ImuHeelStrikeDetector",
    "MlpPhasorRegressor",
    "OnlinePhaseEstimator",
    "PhaseErrors",
    "PhaseLabels",
    "PhaseModel",
    "PhaseTracker",
    "PhasorRegressor",
    "ProtocolResult",
    "TrackerConfig",
    "build_features",
    "evaluate_phase",
    "evaluate_strike_prediction",
    "evaluate_strike_timing",
    "fit_phase_model",
    "label_phase",
    "label_walk",
    "load_model",
    "make_regressor",
    "parse_fsr_threshold",
    "phase_to_phasor",
    "phasor_to_phase",
    "plot_phase_error_histogram",
    "predict_rows",
    "predict_walk",
    "run_protocol",
    "save_model",
    "strike_prediction_errors",
    "track_phase",
    "warn_if_rate_differs",
    "wrap_phase_error",
]
