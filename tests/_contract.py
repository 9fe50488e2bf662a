"""Contract tests shared by every estimator test class (inherit the mixin, set the hooks).

A test class sets ``estimator_class`` and implements ``make_estimator()`` and
``run_action(est)`` (calls the action method on small known data and returns its result).
"""

from __future__ import annotations

import inspect

from sklearn.base import clone


class EstimatorContract:
    estimator_class: type

    def make_estimator(self):
        return self.estimator_class()

    def run_action(self, est):  # pragma: no cover - each class implements it
        raise NotImplementedError

    def test_init_is_keyword_only(self):
        sig = inspect.signature(self.estimator_class.__init__)
        params = [p for name, p in sig.parameters.items() if name != "self"]
        assert all(p.kind is inspect.Parameter.KEYWORD_ONLY for p in params), params

    def test_init_only_stores_params(self):
        est = self.make_estimator()
        params = est.get_params(deep=False)
        for name, value in params.items():
            assert getattr(est, name) is value
        assert not [k for k in vars(est) if k.endswith("_") and not k.startswith("_")]

    def test_action_returns_self_and_sets_results(self):
        est = self.make_estimator()
        out = self.run_action(est)
        assert out is est
        assert [k for k in vars(est) if k.endswith("_") and not k.startswith("_")]

    def test_clone_keeps_params(self):
        est = self.make_estimator()
        twin = clone(est)
        assert twin is not est
        assert set(twin.get_params(deep=False)) == set(est.get_params(deep=False))

    def test_every_parameter_documented(self):
        doc = inspect.getdoc(self.estimator_class) or ""
        for name in self.estimator_class().get_params(deep=False):
            assert name in doc, f"parameter {name!r} not documented in {self.estimator_class.__name__}"
