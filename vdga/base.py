"""Estimator base: scikit-learn's contract for every vdga estimator.

Every estimator has a keyword-only ``__init__`` that only stores settings, one action method
(``fit``, ``estimate``, ``detect``) that takes data, validates it, sets results in attributes
ending in ``_`` and returns ``self``; randomness comes through ``random_state``. Inheriting
:class:`sklearn.base.BaseEstimator` gives ``get_params``/``set_params``/``clone`` for free.
Each family (ground plane, phase, calibration, impedance) adds one abstract base on top so that
estimators of a family are interchangeable.
"""

from __future__ import annotations

from sklearn.base import BaseEstimator as _SkBaseEstimator
from sklearn.utils.validation import check_is_fitted

__all__ = ["Estimator", "check_is_fitted"]


class Estimator(_SkBaseEstimator):
    """Root of vdga's estimators (see module docstring for the contract)."""
