import numpy as np
import pytest

from vdga._errors import InputError
from vdga.gait import label_phase

T0 = 1_600_000_000_000_000_000


def _ns(t):
    return T0 + np.rint(np.asarray(t) * 1e9).astype(np.int64)


def test_linear_between_strikes_and_nan_outside():
    strikes = np.array([1.0, 2.0, 3.2, 4.3])
    t = np.arange(0.0, 5.0, 0.01)
    lab = label_phase(_ns(t), _ns(strikes))
    inside = (t >= 1.0) & (t < 4.3)
    assert np.all(np.isnan(lab.phase[~inside]))
    k = np.searchsorted(strikes, t[inside], side="right") - 1
    expected = (t[inside] - strikes[k]) / (strikes[k + 1] - strikes[k])
    np.testing.assert_allclose(lab.phase[inside], expected, atol=1e-9)
    assert lab.n_excluded == 0
    assert np.all((lab.phase[inside] >= 0) & (lab.phase[inside] < 1))
    np.testing.assert_array_equal(lab.stride_index[inside], k)


def test_missed_strike_and_stop_are_excluded_and_counted():
    # strides of 1 s, one missed strike (2 s), a stop (6 s), a spurious strike (0.2 s)
    strikes = np.array([0, 1, 2, 4, 5, 11, 12, 12.2, 13, 14.0])
    t = np.arange(0.0, 15.0, 0.01)
    lab = label_phase(_ns(t), _ns(strikes))
    bad = [(2, 4), (5, 11), (11, 12), (12, 12.2), (12.2, 13)]
    assert lab.n_excluded == len(bad)
    for a, b in bad:
        m = (t >= a) & (t < b)
        assert np.all(np.isnan(lab.phase[m])), (a, b)
    m = (t >= 0) & (t < 2)
    np.testing.assert_allclose(lab.phase[m], t[m] % 1.0, atol=1e-9)
    np.testing.assert_array_equal(
        lab.stride_ok, [True, True, False, True, False, False, False, False, True]
    )


def test_absolute_bounds():
    strikes = np.array([0.0, 3.0, 6.0, 9.0])  # all 3 s > max_stride_s
    lab = label_phase(_ns(np.arange(0, 9, 0.1)), _ns(strikes), max_stride_s=2.5)
    assert lab.n_excluded == 3 and not np.isfinite(lab.phase).any()


@pytest.mark.parametrize(
    ("t", "hs", "kw", "match"),
    [
        (np.arange(3.0), np.arange(3), {}, "integer"),
        (np.arange(3), np.array([2, 1]), {}, "increasing"),
        (np.arange(3), np.arange(3), {"min_stride_s": 3.0, "max_stride_s": 2.0}, "min_stride_s"),
        (np.zeros((2, 2), int), np.arange(3), {}, "1-D"),
    ],
)
def test_bad_inputs(t, hs, kw, match):
    with pytest.raises(InputError, match=match):
        label_phase(t, hs, **kw)
