"""Ankle mechanical impedance (dissertation ch. 2-5).

Estimators of one family (:class:`ImpedanceEstimator`, ``estimate(angle_rad, torque_nm, *,
rate_hz) -> self``):

- :class:`SecondOrderImpedance`: parametric ``torque = I q'' + B q' + K q + c`` by least
  squares on pre-filtered signals (ch. 3.4, 4.4), with ch. 4's residual outlier rejection;
- :class:`IrfImpedance`: non-parametric two-sided impulse response function by least
  squares on lagged angles; K is its static gain, B and I its moments;
- :class:`EnsembleTimeVaryingImpedance`: K(t), B(t), I(t) over an ensemble of event-aligned
  trials, by ensemble least squares per time bin (ch. 5).

:class:`ForcePlateInertia` identifies a force plate's inertial parameters from an unloaded
calibration run and predicts its inertial wrench for removal from loaded trials (ch. 2).
:func:`quasi_stiffness` (with :func:`controlled_dorsiflexion`) gives the moment-angle slope of
walking data without perturbations.

:func:`simulate_ankle` and :func:`simulate_ankle_ensemble` generate records with known
impedance for tests and examples; :func:`simulate_force_plate` an unloaded plate run.
"""

from vdga.impedance._base import ImpedanceEstimator, derivatives, prefilter, vaf_percent
from vdga.impedance._forceplate import (
    ForcePlateInertia,
    ForcePlateRun,
    inertia_tensor,
    simulate_force_plate,
)
from vdga.impedance._irf import IrfImpedance
from vdga.impedance._parametric import SecondOrderImpedance
from vdga.impedance._quasi import QuasiStiffness, controlled_dorsiflexion, quasi_stiffness
from vdga.impedance._sim import (
    AnkleEnsemble,
    AnkleRecord,
    simulate_ankle,
    simulate_ankle_ensemble,
    stance_stiffness_profile,
)
from vdga.impedance._timevarying import EnsembleTimeVaryingImpedance

__all__ = [
    "AnkleEnsemble",
    "AnkleRecord",
    "EnsembleTimeVaryingImpedance",
    "ForcePlateInertia",
    "ForcePlateRun",
    "ImpedanceEstimator",
    "IrfImpedance",
    "QuasiStiffness",
    "SecondOrderImpedance",
    "controlled_dorsiflexion",
    "derivatives",
    "inertia_tensor",
    "prefilter",
    "quasi_stiffness",
    "simulate_ankle",
    "simulate_ankle_ensemble",
    "simulate_force_plate",
    "stance_stiffness_profile",
    "vaf_percent",
]
