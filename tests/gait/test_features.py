import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.gait._synth import synth_walk
from vdga._errors import InputError
from vdga.gait import FeatureSpec, GroundSeries, build_features

T0 = 1_650_000_000_000_000_000


def _imu(n=200, seed=0):
    rng = np.random.default_rng(seed)
    t = T0 + np.arange(n, dtype=np.int64) * 10_000_000
    return (
        t,
        rng.normal(size=(n, 3)),
        rng.normal(size=(n, 3)) + np.array([0, 0, 9.8]),
        Rotation.random(n, random_state=seed).as_quat(),
    )


def test_xa_is_gyro_then_accel():
    t, g, a, _ = _imu()
    X, names = build_features(t, g, a, features="imu")
    np.testing.assert_array_equal(X, np.hstack([g, a]))
    assert names == ["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"]


def test_xb_ground_previous_and_linear():
    t, g, a, _ = _imu()
    # planes every 33 ms, with a gap of no plane (NaN) in the middle
    tg = T0 + 5_000_000 + np.arange(60, dtype=np.int64) * 33_000_000
    h = 0.3 + 0.001 * np.arange(60)
    n = np.tile([0.0, -0.6, -0.8], (60, 1))
    h[20:25] = np.nan
    ground = GroundSeries(tg, n, h)
    X, names = build_features(t, g, a, ground=ground, features="imu+ground")
    assert names[6:] == ["n_c_x", "n_c_y", "n_c_z", "height"]
    assert np.all(np.isnan(X[0, 6:]))  # before the first plane
    # "previous": the latest plane with a height at or before each IMU instant
    ok = np.isfinite(h)
    for i in (1, 50, 77, 199):
        k = np.flatnonzero(ok & (tg <= t[i]))[-1]
        assert X[i, 9] == h[k]
    spec = FeatureSpec(("gyro", "accel", "ground_normal", "ground_height"), ground_interp="linear")
    XL, _ = build_features(t, g, a, ground=ground, features=spec)
    i = 10  # between planes 2 and 3
    w = (t[i] - tg[2]) / (tg[3] - tg[2])
    assert XL[i, 9] == pytest.approx(h[2] + w * (h[3] - h[2]))
    np.testing.assert_allclose(XL[5:, 6:9], np.broadcast_to(n[0], XL[5:, 6:9].shape), atol=1e-12)


def test_gravity_group_is_world_up_in_sensor_frame():
    t, g, a, q = _imu()
    X, _ = build_features(t, g, a, quat_xyzw=q, features="imu+orient")
    np.testing.assert_allclose(X[:, 6:9], Rotation.from_quat(q).inv().apply([0, 0, 1]))


def test_lags_and_filters_are_causal():
    w = synth_walk(duration_s=8.0, seed=2)
    X, names = build_features(
        w.stamp_ns, w.gyro_rad_s, w.accel_m_s2, quat_xyzw=w.quat_xyzw, ground=w.ground,
        features="imu+orient+ground+lags",
    )  # fmt: skip
    # Changing the future must not change the past.
    g2 = w.gyro_rad_s.copy()
    g2[400:] += 5.0
    X2, _ = build_features(
        w.stamp_ns, g2, w.accel_m_s2, quat_xyzw=w.quat_xyzw, ground=w.ground,
        features="imu+orient+ground+lags",
    )  # fmt: skip
    np.testing.assert_array_equal(X[:400], X2[:400])
    assert not np.allclose(X[400:], X2[400:])
    spec = FeatureSpec.parse("imu+orient+ground+lags")
    assert len(names) == 13 * (1 + len(spec.lags_s) + len(spec.ema_tau_s))
    lag = spec.lag_samples[0]
    s = int(np.argmax(np.isfinite(X).all(axis=1)))
    np.testing.assert_array_equal(X[s + lag + 5, 13:16], X[s + 5, 0:3])


@pytest.mark.parametrize(
    ("features", "kw", "match"),
    [
        ("imu+magic", {}, "unknown feature token"),
        ("", {}, "features must be"),
        ("imu+ground", {}, "needs ground"),
        ("imu+orient", {}, "orientation"),
    ],
)
def test_bad_feature_requests(features, kw, match):
    t, g, a, _ = _imu()
    with pytest.raises(InputError, match=match):
        build_features(t, g, a, features=features, **kw)


def test_bad_imu_shapes():
    t, g, a, _ = _imu()
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        build_features(t, g[:, :2], a)
    g[3, 1] = np.nan
    with pytest.raises(InputError, match="NaN"):
        build_features(t, g, a)
