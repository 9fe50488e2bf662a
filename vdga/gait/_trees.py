"""Gradient-boosted trees on the phasor, stored as plain arrays (no pickle) and evaluated
vectorised over all trees at once."""

from __future__ import annotations

import numpy as np

from vdga._errors import ConfigError
from vdga.base import check_is_fitted
from vdga.gait._models import BasePhaseRegressor, _check_xy, phase_to_phasor

__all__ = ["GbmPhasorRegressor", "TreeArrays"]


class TreeArrays:
    """A fitted ensemble as flat arrays (all trees of both phasor components).

    Attributes
    ----------
    feature : ndarray, shape (M,), int
        Split feature of each node (0 at leaves).
    threshold : ndarray, shape (M,)
        A sample goes right when its feature is > threshold (+inf at leaves).
    child : ndarray, shape (M, 2), int
        Left / right child, global node indices; a leaf points to itself twice, so that every
        tree can be stepped the same number of times (``depth``).
    value : ndarray, shape (M,)
        Leaf values (0 at split nodes), learning rate included.
    roots : ndarray, shape (T,), int
    output : ndarray, shape (T,), int
        Which phasor component (0 cos, 1 sin) a tree adds to.
    baseline : ndarray, shape (2,)
    depth : int
        Longest root-to-leaf path.
    """

    __slots__ = ("_child_flat", "_split", "_w", "baseline", "child", "depth", "feature", "output",
                 "roots", "threshold", "value")  # fmt: skip

    def __init__(self, feature, threshold, child, value, roots, output, baseline, depth) -> None:
        self.feature = np.asarray(feature, dtype=np.intp)
        self.threshold = np.asarray(threshold, dtype=np.float64)
        self.child = np.asarray(child, dtype=np.intp).reshape(-1, 2)
        self.value = np.asarray(value, dtype=np.float64)
        self.roots = np.asarray(roots, dtype=np.intp)
        self.output = np.asarray(output, dtype=np.intp)
        self.baseline = np.asarray(baseline, dtype=np.float64)
        self.depth = int(depth)
        m = self.feature.size
        if not (
            self.threshold.shape == (m,)
            and self.child.shape == (m, 2)
            and self.value.shape == (m,)
            and self.roots.ndim == 1
            and self.output.shape == self.roots.shape
            and self.baseline.shape == (2,)
            and 0 <= self.depth <= 64
        ):
            raise ConfigError("phase model: malformed tree arrays (shapes do not match)")
        if m and (self.child.min() < 0 or self.child.max() >= m or self.roots.max() >= m):
            raise ConfigError("phase model: tree child/root index out of range")
        if np.any((self.output < 0) | (self.output > 1)):
            raise ConfigError("phase model: tree outputs must be 0 (cos) or 1 (sin)")
        # (T, 2) one-hot of each tree's output: the leaf values summed per component by one
        # matrix product.
        self._w = np.eye(2)[self.output]
        self._child_flat = self.child.ravel().copy()
        # Trees of the cos component first, then those of sin (as exported): one reduceat
        # sums each component's leaves (cheaper than the product for a single row).
        k = int(np.sum(self.output == 0))
        ordered = np.all(self.output[:k] == 0) and 0 < k < self.output.size
        self._split = np.array([0, k]) if ordered else None

    def check_features(self, n_features: int) -> None:
        if self.feature.size and (self.feature.min() < 0 or self.feature.max() >= n_features):
            raise ConfigError("phase model: a tree splits on a feature the model does not have")

    def predict(self, X: np.ndarray) -> np.ndarray:
        """Phasor (N, 2) for finite predictors X (N, F)."""
        node = np.broadcast_to(self.roots, (X.shape[0], self.roots.size))
        rows = np.arange(X.shape[0])[:, None]
        for _ in range(self.depth):
            right = X[rows, self.feature[node]] > self.threshold[node]
            node = self.child[node, right.view(np.int8)]
        return self.value[node] @ self._w + self.baseline

    def predict_one(self, x: np.ndarray) -> np.ndarray:
        """Phasor (2,) for one predictor vector x (F,): the same numbers as ``predict``
        (all trees step down together, three small array operations per level)."""
        # Every node's comparison at once (one take and one compare over the M nodes, ~2500
        # for the default model), then each level only looks its nodes' results up: fewer
        # numpy calls, which is what a single sample costs (~8 % less than comparing per level).
        right = x.take(self.feature) > self.threshold
        node = self.roots
        child = self._child_flat
        for _ in range(self.depth):
            # 1-D take on the flat (M * 2) child table: ~10 % cheaper than 2-D indexing.
            node = child.take((node << 1) | right.take(node))
        if self._split is None:
            return self.value[node] @ self._w + self.baseline
        return np.add.reduceat(self.value.take(node), self._split) + self.baseline

    def to_dict(self) -> dict:
        return {
            "feature": self.feature.tolist(),
            "threshold": [t if np.isfinite(t) else 1e308 for t in self.threshold.tolist()],
            "child": self.child.ravel().tolist(),
            "value": self.value.tolist(),
            "roots": self.roots.tolist(),
            "output": self.output.tolist(),
            "baseline": self.baseline.tolist(),
            "depth": self.depth,
        }

    @classmethod
    def from_dict(cls, d: dict) -> TreeArrays:
        try:
            return cls(
                d["feature"], d["threshold"], d["child"], d["value"], d["roots"], d["output"],
                d["baseline"], d["depth"],
            )  # fmt: skip
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"phase model: malformed tree arrays ({exc})") from None


def _export(hgbs) -> TreeArrays:
    # scikit-learn's fitted predictors hold each tree as a node table: a sample goes left
    # when x <= num_threshold (our predictors have no NaN, so the missing-value routing
    # is not needed); leaf values already include the learning rate.
    feature, threshold, child, value, roots, output = [], [], [], [], [], []
    depth, base = 0, 0
    for out, h in enumerate(hgbs):
        for (pred,) in h._predictors:
            nd = pred.nodes
            m = nd.shape[0]
            leaf = nd["is_leaf"].astype(bool)
            idx = np.arange(m) + base
            left = np.where(leaf, idx, nd["left"].astype(np.intp) + base)
            right = np.where(leaf, idx, nd["right"].astype(np.intp) + base)
            feature.append(np.where(leaf, 0, nd["feature_idx"]).astype(np.intp))
            threshold.append(np.where(leaf, np.inf, nd["num_threshold"]))
            child.append(np.stack([left, right], axis=1))
            value.append(np.where(leaf, nd["value"], 0.0))
            roots.append(base)
            output.append(out)
            depth = max(depth, int(nd["depth"].max()))
            base += m
    baseline = [float(np.ravel(h._baseline_prediction)[0]) for h in hgbs]
    return TreeArrays(
        np.concatenate(feature), np.concatenate(threshold), np.concatenate(child),
        np.concatenate(value), roots, output, baseline, depth,
    )  # fmt: skip


class GbmPhasorRegressor(BasePhaseRegressor):
    """Gradient boosting on the phasor: scikit-learn's ``HistGradientBoostingRegressor``
    for each of cos 2 pi phi and sin 2 pi phi, exported to flat tree arrays.

    Parameters
    ----------
    max_iter : int
        Boosting rounds (trees) per component.
    learning_rate : float
    max_leaf_nodes : int
    max_depth : int
        Bounds the per-sample cost online (one vectorised step per level).
    min_samples_leaf : int
    l2_regularization : float
    random_state : int

    Attributes
    ----------
    trees_ : TreeArrays
    n_features_in_ : int
    """

    def __init__(
        self,
        *,
        max_iter: int = 60,
        learning_rate: float = 0.25,
        max_leaf_nodes: int = 15,
        max_depth: int = 4,
        min_samples_leaf: int = 40,
        l2_regularization: float = 1.0,
        random_state: int = 0,
    ) -> None:
        self.max_iter = max_iter
        self.learning_rate = learning_rate
        self.max_leaf_nodes = max_leaf_nodes
        self.max_depth = max_depth
        self.min_samples_leaf = min_samples_leaf
        self.l2_regularization = l2_regularization
        self.random_state = random_state

    def fit(self, X, y) -> GbmPhasorRegressor:
        """Fit on predictors X (N, F) and phases y (N,) in [0, 1)."""
        from sklearn.ensemble import HistGradientBoostingRegressor

        X, y = _check_xy(X, y)
        P = phase_to_phasor(y)
        hgbs = []
        for c in range(2):
            h = HistGradientBoostingRegressor(
                max_iter=int(self.max_iter),
                learning_rate=float(self.learning_rate),
                max_leaf_nodes=int(self.max_leaf_nodes),
                max_depth=int(self.max_depth),
                min_samples_leaf=int(self.min_samples_leaf),
                l2_regularization=float(self.l2_regularization),
                early_stopping=False,
                random_state=self.random_state,
            )
            hgbs.append(h.fit(X, P[:, c]))
        self.trees_ = _export(hgbs)
        self.n_features_in_ = X.shape[1]
        return self

    def predict_phasor(self, X) -> np.ndarray:
        """Regressed [cos, sin], shape (N, 2)."""
        check_is_fitted(self, "trees_")
        X = _check_xy(X)
        out = np.empty((X.shape[0], 2))
        for b0 in range(0, X.shape[0], 4096):  # (rows, trees) node indices a block at a time
            out[b0 : b0 + 4096] = self.trees_.predict(X[b0 : b0 + 4096])
        return out

    def to_arrays(self) -> dict:
        check_is_fitted(self, "trees_")
        n = self.n_features_in_
        return {
            "kind": "trees",
            "x_mean": [0.0] * n,
            "x_scale": [1.0] * n,
            "trees": self.trees_.to_dict(),
            "activation": "identity",
            "params": self.get_params(),
        }
