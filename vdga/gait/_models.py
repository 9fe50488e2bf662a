"""Phase regressors (phasor form, dissertation eqs. 7.4, 7.7) and their JSON persistence."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from sklearn.base import RegressorMixin

from vdga._errors import ConfigError, InputError
from vdga.base import Estimator, check_is_fitted
from vdga.gait._evaluate import wrap_phase_error
from vdga.gait._features import FeatureSpec
from vdga.gait._tracker import TrackerConfig

__all__ = [
    "MODEL_FORMAT_VERSION",
    "BasePhaseRegressor",
    "MlpPhasorRegressor",
    "PhaseModel",
    "PhasorRegressor",
    "load_model",
    "phase_to_phasor",
    "phasor_to_phase",
    "save_model",
]

MODEL_FORMAT_VERSION = 1


def phase_to_phasor(phase: np.ndarray) -> np.ndarray:
    """[cos 2 pi phi, sin 2 pi phi] (eq. 7.4), shape (N, 2), from phases (N,) in cycles."""
    a = 2.0 * np.pi * np.asarray(phase, dtype=np.float64)
    return np.stack([np.cos(a), np.sin(a)], axis=1)


def phasor_to_phase(phasor: np.ndarray) -> np.ndarray:
    """atan2 unpacking (eq. 7.7) to [0, 1) cycles, shape (N,) from (N, 2)."""
    P = np.asarray(phasor, dtype=np.float64)
    return (np.arctan2(P[:, 1], P[:, 0]) / (2.0 * np.pi)) % 1.0


def _check_xy(X, y=None):
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2 or X.shape[0] == 0:
        raise InputError(f"X must be a non-empty 2-D array, got shape {X.shape}")
    if not np.all(np.isfinite(X)):
        raise InputError("X contains NaN or inf (drop rows without features first)")
    if y is None:
        return X
    y = np.asarray(y, dtype=np.float64).reshape(-1)
    if y.size != X.shape[0]:
        raise InputError(f"y has {y.size} rows, X has {X.shape[0]}")
    if not np.all(np.isfinite(y)) or np.any((y < 0) | (y >= 1)):
        raise InputError("y must be gait phases in [0, 1) (drop unlabelled samples first)")
    return X, y


class BasePhaseRegressor(RegressorMixin, Estimator):
    """Family base: ``fit(X, phase)``, ``predict(X) -> phase``, ``predict_phasor(X)``.

    ``score`` is minus the circular RMSE in cycles (higher is better, as scikit-learn's
    model selection expects). ``to_arrays()`` exports the fitted model as plain arrays.
    """

    def predict_phasor(self, X) -> np.ndarray:
        raise NotImplementedError

    def predict(self, X) -> np.ndarray:
        """Phase in [0, 1), shape (N,)."""
        return phasor_to_phase(self.predict_phasor(X))

    def score(self, X, y, sample_weight=None) -> float:
        e = wrap_phase_error(self.predict(X), np.asarray(y, dtype=np.float64))
        return -float(np.sqrt(np.average(e**2, weights=sample_weight)))

    def to_arrays(self) -> dict:
        raise NotImplementedError

    def _fit_consuming(self, X, y) -> BasePhaseRegressor:
        """``fit`` on a training matrix the caller gives up: it may be overwritten (a
        regressor that standardises it in place spares a copy of it). By default, ``fit``."""
        return self.fit(X, y)


class PhasorRegressor(BasePhaseRegressor):
    """Least squares on the phasor (dissertation 7.2.2): each of cos 2 pi phi and sin 2 pi phi
    fit linearly, phase unpacked with atan2.

    Parameters
    ----------
    alpha : float
        Ridge penalty on standardised predictors; 0 is the dissertation's ordinary least
        squares.

    Attributes
    ----------
    coef_ : ndarray, shape (2, F)
        Phasor coefficients on standardised predictors.
    intercept_ : ndarray, shape (2,)
    x_mean_, x_scale_ : ndarray, shape (F,)
        Standardisation of the predictors.
    n_features_in_ : int
    """

    def __init__(self, *, alpha: float = 0.0) -> None:
        self.alpha = alpha

    def fit(self, X, y) -> PhasorRegressor:
        """Fit on predictors X (N, F) and phases y (N,) in [0, 1)."""
        return self._fit(X, y, overwrite_x=False)

    def _fit_consuming(self, X, y) -> PhasorRegressor:
        # Standardised in place: the same numbers with one training matrix less.
        return self._fit(X, y, overwrite_x=True)

    def _fit(self, X, y, *, overwrite_x: bool) -> PhasorRegressor:
        from sklearn.linear_model import LinearRegression, Ridge
        from sklearn.preprocessing import StandardScaler

        X, y = _check_xy(X, y)
        if not self.alpha >= 0:
            raise InputError(f"alpha must be >= 0, got {self.alpha!r}")
        sc = StandardScaler().fit(X)
        Z = sc.transform(X, copy=not overwrite_x)
        # Z is ours: centred in place rather than copied once more (same numbers, one
        # training matrix less at the fit's peak).
        lin = (
            LinearRegression(copy_X=False)
            if self.alpha == 0
            else Ridge(alpha=float(self.alpha), copy_X=False)
        )
        lin.fit(Z, phase_to_phasor(y))
        del Z
        self.x_mean_ = sc.mean_
        self.x_scale_ = sc.scale_
        self.coef_ = np.atleast_2d(lin.coef_)
        self.intercept_ = np.asarray(lin.intercept_, dtype=np.float64)
        self.n_features_in_ = X.shape[1]
        return self

    def predict_phasor(self, X) -> np.ndarray:
        """Regressed [cos, sin], shape (N, 2)."""
        check_is_fitted(self, "coef_")
        X = _check_xy(X)
        return ((X - self.x_mean_) / self.x_scale_) @ self.coef_.T + self.intercept_

    def to_arrays(self) -> dict:
        check_is_fitted(self, "coef_")
        return {
            "kind": "linear",
            "x_mean": self.x_mean_.tolist(),
            "x_scale": self.x_scale_.tolist(),
            "layers": [{"W": self.coef_.T.tolist(), "b": self.intercept_.tolist()}],
            "activation": "identity",
            "params": self.get_params(),
        }


class MlpPhasorRegressor(BasePhaseRegressor):
    """A small multilayer perceptron on the phasor (scikit-learn's ``MLPRegressor``).

    Parameters
    ----------
    hidden_layer_sizes : tuple of int
        Hidden units per layer.
    alpha : float
        L2 penalty.
    max_iter : int
        Maximum epochs of Adam.
    early_stopping : bool
        Hold out 10% of the training rows to stop early.
    random_state : int
        Seed of the weight initialisation and shuffling.

    Attributes
    ----------
    coefs_, intercepts_ : list of ndarray
        Layer weights (F, H1), ..., (Hk, 2) and biases.
    x_mean_, x_scale_ : ndarray, shape (F,)
    n_iter_ : int
    n_features_in_ : int
    """

    def __init__(
        self,
        *,
        hidden_layer_sizes: tuple[int, ...] = (48,),
        alpha: float = 1e-3,
        max_iter: int = 200,
        early_stopping: bool = True,
        random_state: int = 0,
    ) -> None:
        self.hidden_layer_sizes = hidden_layer_sizes
        self.alpha = alpha
        self.max_iter = max_iter
        self.early_stopping = early_stopping
        self.random_state = random_state

    def fit(self, X, y) -> MlpPhasorRegressor:
        """Fit on predictors X (N, F) and phases y (N,) in [0, 1)."""
        import warnings

        from sklearn.exceptions import ConvergenceWarning
        from sklearn.neural_network import MLPRegressor
        from sklearn.preprocessing import StandardScaler

        X, y = _check_xy(X, y)
        sc = StandardScaler().fit(X)
        mlp = MLPRegressor(
            hidden_layer_sizes=tuple(self.hidden_layer_sizes),
            activation="tanh",
            alpha=float(self.alpha),
            max_iter=int(self.max_iter),
            early_stopping=bool(self.early_stopping),
            n_iter_no_change=8,
            random_state=self.random_state,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ConvergenceWarning)
            mlp.fit(sc.transform(X), phase_to_phasor(y))
        self.x_mean_ = sc.mean_
        self.x_scale_ = sc.scale_
        self.coefs_ = [np.asarray(w) for w in mlp.coefs_]
        self.intercepts_ = [np.asarray(b) for b in mlp.intercepts_]
        self.n_iter_ = int(mlp.n_iter_)
        self.n_features_in_ = X.shape[1]
        return self

    def predict_phasor(self, X) -> np.ndarray:
        """Regressed [cos, sin], shape (N, 2)."""
        check_is_fitted(self, "coefs_")
        X = _check_xy(X)
        layers = [{"W": w, "b": b} for w, b in zip(self.coefs_, self.intercepts_, strict=True)]
        return _forward((X - self.x_mean_) / self.x_scale_, layers, "tanh")

    def to_arrays(self) -> dict:
        check_is_fitted(self, "coefs_")
        params = self.get_params()
        params["hidden_layer_sizes"] = list(params["hidden_layer_sizes"])
        return {
            "kind": "mlp",
            "x_mean": self.x_mean_.tolist(),
            "x_scale": self.x_scale_.tolist(),
            "layers": [
                {"W": w.tolist(), "b": b.tolist()}
                for w, b in zip(self.coefs_, self.intercepts_, strict=True)
            ],
            "activation": "tanh",
            "params": params,
        }


def _forward(Z: np.ndarray, layers: list[dict], activation: str) -> np.ndarray:
    # The fitted network's forward pass on plain arrays: what a loaded model and the online
    # estimator run, with no scikit-learn object to rebuild (and so nothing to unpickle).
    h = Z
    for i, layer in enumerate(layers):
        h = h @ layer["W"] + layer["b"]
        if i < len(layers) - 1 and activation == "tanh":
            h = np.tanh(h)
    return h


_REGRESSORS = {"phasor": PhasorRegressor, "mlp": MlpPhasorRegressor}


@dataclass
class PhaseModel:
    """A fitted phase model as plain data: features, regressor arrays, tracker, provenance.

    Attributes
    ----------
    features : FeatureSpec
    regressor : dict
        ``kind`` ("linear" | "mlp"), ``x_mean``/``x_scale`` (F,), ``layers`` [{W (in, out),
        b (out,)}], ``activation``, ``params`` (the estimator's settings).
    tracker : TrackerConfig or None
        Phase-locked loop applied after the regression (None: raw regression).
    fsr_threshold : float or "auto"
        Labelling threshold used for training (reused by ``vdga gait eval``).
    meta : dict
        Provenance: training recordings, sample counts, training metrics.
    """

    features: FeatureSpec
    regressor: dict
    tracker: TrackerConfig | None = None
    fsr_threshold: float | str = 2.1
    meta: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        r = self.regressor
        self._trees = None
        if isinstance(r, dict) and r.get("kind") == "trees":
            self._post_init_trees(r)
            return
        try:
            if r["kind"] not in ("linear", "mlp") or r["activation"] not in ("identity", "tanh"):
                raise ConfigError(
                    f"unknown regressor kind/activation {r['kind']!r}/{r['activation']!r}"
                )
            mean = np.asarray(r["x_mean"], dtype=np.float64)
            scale = np.asarray(r["x_scale"], dtype=np.float64)
            layers = [
                {
                    "W": np.asarray(L["W"], dtype=np.float64),
                    "b": np.asarray(L["b"], dtype=np.float64),
                }
                for L in r["layers"]
            ]
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"phase model: malformed regressor ({exc})") from None
        n_in = len(self.features.names)
        if mean.shape != (n_in,) or scale.shape != (n_in,) or not np.all(scale > 0):
            raise ConfigError(
                f"phase model: scaler has {mean.shape} entries, features {n_in} ({self.features.name})"
            )
        prev = n_in
        for L in layers:
            if L["W"].ndim != 2 or L["W"].shape[0] != prev or L["b"].shape != (L["W"].shape[1],):
                raise ConfigError("phase model: layer shapes do not chain")
            prev = L["W"].shape[1]
        if prev != 2:
            raise ConfigError("phase model: the last layer must output the 2 phasor components")
        self._mean, self._scale, self._layers = mean, scale, layers

    def _post_init_trees(self, r: dict) -> None:
        from vdga.gait._trees import TreeArrays

        n_in = len(self.features.names)
        if not isinstance(r.get("trees"), dict):
            raise ConfigError("phase model: a tree model needs its 'trees' arrays")
        self._trees = TreeArrays.from_dict(r["trees"])
        self._trees.check_features(n_in)
        self._mean, self._scale, self._layers = np.zeros(n_in), np.ones(n_in), []

    @property
    def trees(self):
        """The tree arrays (:class:`vdga.gait._trees.TreeArrays`) of a tree model, else None."""
        return self._trees

    @classmethod
    def from_regressor(
        cls, regressor: BasePhaseRegressor, features: FeatureSpec, **kw
    ) -> PhaseModel:
        return cls(features=features, regressor=regressor.to_arrays(), **kw)

    @property
    def layers(self) -> list[dict]:
        return self._layers

    @property
    def x_mean(self) -> np.ndarray:
        return self._mean

    @property
    def x_scale(self) -> np.ndarray:
        return self._scale

    def predict_phasor(self, X: np.ndarray) -> np.ndarray:
        """Regressed phasor (N, 2) for predictors X (N, F); NaN rows stay NaN."""
        X = np.asarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self._mean.size:
            raise InputError(f"X must be (N, {self._mean.size}), got {X.shape}")
        if self._trees is not None:
            out = np.full((X.shape[0], 2), np.nan)
            ok = np.all(np.isfinite(X), axis=1)
            rows = np.flatnonzero(ok)
            for b0 in range(0, rows.size, 4096):
                r = rows[b0 : b0 + 4096]
                out[r] = self._trees.predict(X[r])
            return out
        return _forward((X - self._mean) / self._scale, self._layers, self.regressor["activation"])

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Raw (untracked) phase (N,) in [0, 1)."""
        return phasor_to_phase(self.predict_phasor(X))

    def to_dict(self) -> dict:
        return {
            "format": "vdga-gait-phase-model",
            "version": MODEL_FORMAT_VERSION,
            "feature_names": self.features.names,
            "features": self.features.to_dict(),
            "regressor": self.regressor,
            "tracker": None if self.tracker is None else self.tracker.to_dict(),
            "fsr_threshold": self.fsr_threshold,
            "meta": self.meta,
        }

    @classmethod
    def from_dict(cls, d: dict) -> PhaseModel:
        if not isinstance(d, dict) or d.get("format") != "vdga-gait-phase-model":
            raise ConfigError("not a vdga gait phase model (missing format tag)")
        if d.get("version") != MODEL_FORMAT_VERSION:
            raise ConfigError(
                f"phase model format version {d.get('version')!r}; this vdga reads {MODEL_FORMAT_VERSION}"
            )
        try:
            spec = FeatureSpec.from_dict(d["features"])
            tracker = None if d.get("tracker") is None else TrackerConfig(**d["tracker"])
        except (KeyError, TypeError, ValueError, InputError) as exc:
            raise ConfigError(f"phase model: bad features/tracker section ({exc})") from None
        if list(d.get("feature_names", [])) != spec.names:
            raise ConfigError("phase model: feature_names do not match its feature spec")
        return cls(spec, d["regressor"], tracker, d.get("fsr_threshold", 2.1), d.get("meta", {}))


def save_model(path: str | Path, model: PhaseModel) -> Path:
    """Write a phase model as JSON (data only)."""
    path = Path(path)
    path.write_text(json.dumps(model.to_dict(), indent=1) + "\n")
    return path


def load_model(path: str | Path) -> PhaseModel:
    """Read a phase model written by :func:`save_model`. Parses JSON only: nothing in the
    file is executed or unpickled."""
    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such model file") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not a JSON phase model ({exc})") from None
    except RecursionError:  # a hostile file: arrays or objects nested thousands deep
        raise ConfigError(
            f"{path}: not a phase model (JSON nested too deeply); expected a file written by "
            "`vdga gait fit`"
        ) from None
    try:
        return PhaseModel.from_dict(d)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def make_regressor(kind: str, **params) -> BasePhaseRegressor:
    """A regressor by name: ``phasor`` (least squares / ridge), ``mlp`` or ``gbm``."""
    if kind == "gbm":
        from vdga.gait._trees import GbmPhasorRegressor

        return GbmPhasorRegressor(**params)
    if kind not in _REGRESSORS:
        raise ConfigError(f"unknown regressor {kind!r}; known: {sorted(_REGRESSORS)}")
    return _REGRESSORS[kind](**params)
