"""GyroOrientationSmoother against known truth: a synthetic fast shank-like rotation with a
noisy fused orientation and a noisy, biased gyro; and a short simulated walk
(truth: ``/truth/imu_pose``)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from tests._contract import EstimatorContract
from vdga._errors import InputError
from vdga.geometry import GyroOrientationSmoother, _smooth

FS = 100.0
NOISE_DEG = 0.3
GYRO_BIAS = np.array([0.005, -0.004, 0.006])


def truth_rotation(t_s: np.ndarray) -> Rotation:
    """Shank-like motion: 1 Hz sagittal swing of +-35 deg with a harmonic, a roll wobble and a
    turning heading (peak rate ~4.5 rad/s)."""
    phase = 2 * np.pi * t_s
    pitch = np.radians(35.0) * np.sin(phase) + np.radians(10.0) * np.sin(2 * phase + 0.4)
    roll = np.radians(6.0) * np.sin(phase + 1.0)
    heading = 0.2 * t_s + 0.6 * np.sin(2 * np.pi * t_s / 7.0)
    return Rotation.from_euler("zyx", np.column_stack([heading, pitch, roll]))


def body_rate(t_s: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """True angular velocity in S (body frame), rad/s (N, 3), by a central difference."""
    return (truth_rotation(t_s - h).inv() * truth_rotation(t_s + h)).as_rotvec() / (2 * h)


def synthetic(duration_s=20.0, seed=0, slow_bias: Rotation | None = None):
    """Stamps (N,) ns, measured quaternions (N, 4), gyro (N, 3), truth Rotation (N)."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, duration_s, 1.0 / FS)
    R_true = truth_rotation(t)
    gyro = body_rate(t) + GYRO_BIAS + rng.normal(0.0, 0.01, (t.size, 3))
    noise = Rotation.from_rotvec(rng.normal(0.0, np.radians(NOISE_DEG), (t.size, 3)))
    R_meas = R_true * noise
    if slow_bias is not None:
        R_meas = slow_bias * R_meas
    stamp_ns = (2_000_000_000 + np.round(t * 1e9)).astype(np.int64)
    return stamp_ns, R_meas.as_quat(), gyro, R_true


def angle_deg(q: np.ndarray, R: Rotation) -> np.ndarray:
    return np.degrees((Rotation.from_quat(q) * R.inv()).magnitude())


def heading(R: Rotation) -> np.ndarray:
    """Heading of S's x axis in W, rad (N,)."""
    x = R.apply([1.0, 0.0, 0.0])
    return np.arctan2(x[:, 1], x[:, 0])


class TestGyroOrientationSmoother(EstimatorContract):
    estimator_class = GyroOrientationSmoother

    def run_action(self, est):
        t, q, w, _ = synthetic(duration_s=2.0)
        return est.fit(t, q, w)

    def test_removes_white_noise_without_lag(self):
        t, q, w, R_true = synthetic()
        est = GyroOrientationSmoother().fit(t, q, w)
        raw = angle_deg(q, R_true)
        sm = angle_deg(est.quat_xyzw_, R_true)
        assert est.smoothed_.all() and est.n_segments_ == 1
        # 51 samples per window: the noise falls ~7x; the gyro's noise and bias add a little.
        assert np.median(sm) < 0.3 * np.median(raw), (np.median(sm), np.median(raw))
        assert np.percentile(sm, 95) < 0.3 * np.percentile(raw, 95)
        # No lag: where the shank turns fastest the error is as small as elsewhere.
        fast = np.linalg.norm(body_rate((t - t[0]) / 1e9), axis=1)
        fast = fast > np.percentile(fast, 90)
        assert np.median(sm[fast]) < 0.3 * np.median(raw[fast])
        # The correction is the noise it removed (~0.3 deg per axis).
        assert 0.3 < est.correction_rms_deg_ < 0.8
        # Control: averaging the orientation without the gyro (same window) lags and blurs
        # the swing by degrees, so the gyro carries the motion.
        k = np.arange(t.size)
        naive = Rotation.concatenate(
            [Rotation.from_quat(q[max(0, i - 25) : i + 26]).mean() for i in k[::50]]
        )
        assert np.median(angle_deg(naive.as_quat(), R_true[k[::50]])) > 2.0

    def test_keeps_slow_yaw_and_tilt(self):
        # A slowly varying world-frame error (a 20 deg heading offset drifting, a 3 deg tilt):
        # the smoother must keep it (the tilt corrector / heading work on it), only the white
        # noise goes.
        tt = np.arange(0.0, 20.0, 1.0 / FS)
        B = Rotation.from_rotvec(
            np.column_stack(
                [
                    np.radians(3.0) * np.sin(2 * np.pi * tt / 30.0),
                    np.radians(-2.0) * np.ones_like(tt),
                    np.radians(20.0) + 0.01 * tt,
                ]
            )
        )
        t, q, w, R_true = synthetic(slow_bias=B)
        qs = GyroOrientationSmoother().smooth(t, q, w)
        err_s = np.degrees((Rotation.from_quat(qs) * (B * R_true).inv()).magnitude())
        err_r = np.degrees((Rotation.from_quat(q) * (B * R_true).inv()).magnitude())
        assert np.median(err_s) < 0.3 * np.median(err_r)
        dh = np.degrees(
            np.angle(np.exp(1j * (heading(Rotation.from_quat(qs)) - heading(B * R_true))))
        )
        dh_raw = np.degrees(
            np.angle(np.exp(1j * (heading(Rotation.from_quat(q)) - heading(B * R_true))))
        )
        assert abs(np.mean(dh)) < 0.05
        assert np.median(np.abs(dh)) < 0.4 * np.median(np.abs(dh_raw))

    def test_drift_free_path_matches_offset_loop(self, monkeypatch):
        t, q, w, R_true = synthetic(duration_s=5.0)
        q_loop = GyroOrientationSmoother().smooth(t, q, w)
        monkeypatch.setattr(_smooth, "_MAX_OFFSETS", 0)
        q_df = GyroOrientationSmoother().smooth(t, q, w)
        d = np.degrees((Rotation.from_quat(q_df) * Rotation.from_quat(q_loop).inv()).magnitude())
        assert d.max() < 0.02
        assert np.median(angle_deg(q_df, R_true)) < 0.3 * np.median(angle_deg(q, R_true))

    def test_fitted_gyro_bias_and_long_window(self):
        # A slow orientation error varying within the window (like a tilt estimate's
        # residual error: 1 deg about world x and y, 6-9 s periods) is averaged out by a long
        # window once the gyro bias is known; the bias itself is recovered.
        tt = np.arange(0.0, 40.0, 1.0 / FS)
        B = Rotation.from_rotvec(
            np.radians(1.0)
            * np.column_stack(
                [np.sin(2 * np.pi * tt / 6.0), np.cos(2 * np.pi * tt / 9.0), np.zeros_like(tt)]
            )
        )
        t, q, w, R_true = synthetic(duration_s=40.0, slow_bias=B)
        raw = angle_deg(q, R_true)
        short = angle_deg(GyroOrientationSmoother().smooth(t, q, w), R_true)
        est = GyroOrientationSmoother(window_s=20.0, gyro_bias="fit").fit(t, q, w)
        long = angle_deg(est.quat_xyzw_, R_true)
        # Within the angle random walk of the gyro noise (0.36 deg over 40 s) and the
        # trapezoidal integration error of the fast swing.
        np.testing.assert_allclose(est.gyro_bias_rad_s_, GYRO_BIAS, atol=1e-3)
        assert np.median(short) > 0.8  # the short window keeps the slow error
        assert np.median(long) < 0.3 * np.median(raw), (np.median(long), np.median(raw))
        assert np.percentile(long, 95) < 0.3 * np.percentile(raw, 95)
        # Without the bias fit the same window drifts by degrees.
        nofit = angle_deg(GyroOrientationSmoother(window_s=20.0).smooth(t, q, w), R_true)
        assert np.median(nofit) > 2 * np.median(long)
        whole = GyroOrientationSmoother(window_s=np.inf, gyro_bias="fit").fit(t, q, w)
        assert np.median(angle_deg(whole.quat_xyzw_, R_true)) < 0.3 * np.median(raw)

    def test_gaps_nan_rows_and_order(self):
        t, q, w, R_true = synthetic(duration_s=6.0)
        # A 0.5 s gap in the middle, with the orientation after it turned by 30 deg: nothing
        # may leak across it.
        keep = (t - t[0] < 2.5e9) | (t - t[0] >= 3.0e9)
        t, q, w = t[keep], q[keep], w[keep]
        R_ref = R_true[keep]
        after = t - t[0] >= 3.0e9
        jump = Rotation.from_euler("z", 30, degrees=True)
        q[after] = (jump * Rotation.from_quat(q[after])).as_quat()
        R_ref = Rotation.concatenate([R_ref[~after], jump * R_ref[after]])
        q[10] = np.nan  # invalid orientation -> NaN row
        w[400] = np.nan  # invalid gyro -> kept as measured, breaks the integration
        est = GyroOrientationSmoother().fit(t, q, w)
        assert np.all(np.isnan(est.quat_xyzw_[10])) and not est.smoothed_[10]
        assert not est.smoothed_[400]
        np.testing.assert_allclose(
            Rotation.from_quat(est.quat_xyzw_[400]).as_matrix(),
            Rotation.from_quat(q[400]).as_matrix(),
            atol=1e-12,
        )
        assert est.n_segments_ == 4  # the gap, and both sides of the gyro NaN
        good = np.isfinite(est.quat_xyzw_[:, 0])
        err = angle_deg(est.quat_xyzw_[good], R_ref[good])
        assert err.max() < 1.0  # a leak across the 30 deg jump would give degrees
        # Rows beside the gap are smoothed (one-sided) and still accurate.
        edge = np.flatnonzero(after)[:5]
        assert est.smoothed_[edge].all()
        assert np.median(angle_deg(est.quat_xyzw_[edge], R_ref[edge])) < 0.3
        # Any input order: the same result, row for row.
        perm = np.random.default_rng(1).permutation(t.size)
        est2 = GyroOrientationSmoother().fit(t[perm], q[perm], w[perm])
        np.testing.assert_allclose(est2.quat_xyzw_, est.quat_xyzw_[perm], atol=1e-12)

    def test_short_series(self):
        t, q, w, _ = synthetic(duration_s=0.02)  # two samples
        est = GyroOrientationSmoother().fit(t[:1], q[:1], w[:1])
        np.testing.assert_allclose(np.abs(est.quat_xyzw_ @ q[0]), 1.0, atol=1e-12)
        assert not est.smoothed_.any()
        est = GyroOrientationSmoother(min_samples=2).fit(t, q, w)
        assert est.smoothed_.all()

    @pytest.mark.parametrize(
        ("kwargs", "change", "match"),
        [
            ({}, "float_stamps", "integer nanoseconds"),
            ({}, "quat_shape", "quaternions of shape"),
            ({}, "gyro_shape", "gyro rates of shape"),
            ({}, "empty", "N >= 1"),
            ({}, "all_nan", "no finite"),
            ({"window_s": 0.0}, None, "window_s"),
            ({"max_gap_s": -1.0}, None, "max_gap_s"),
            ({"min_samples": 0}, None, "min_samples"),
            ({"gyro_bias": "estimate"}, None, "gyro_bias"),
            ({"window_s": float("nan")}, None, "window_s"),
        ],
    )
    def test_bad_input(self, kwargs, change, match):
        t, q, w, _ = synthetic(duration_s=1.0)
        if change == "float_stamps":
            t = t.astype(float)
        elif change == "quat_shape":
            q = q[:, :3]
        elif change == "gyro_shape":
            w = w[:-1]
        elif change == "empty":
            t, q, w = t[:0], q[:0], w[:0]
        elif change == "all_nan":
            q = np.full_like(q, np.nan)
        with pytest.raises(InputError, match=match):
            GyroOrientationSmoother(**kwargs).fit(t, q, w)


def test_simulated_walk(sim_walk_level):
    from vdga.io import open_recording

    path, _ = sim_walk_level
    with open_recording(path) as rec:
        imu = rec.read_imu()
        ts, T = rec.read_truth().imu_pose
    j = np.clip(np.searchsorted(ts, imu.stamp_ns), 0, ts.size - 1)
    assert np.all(ts[j] == imu.stamp_ns)
    R_true = Rotation.from_matrix(T[j, :3, :3])
    qs = GyroOrientationSmoother().smooth(imu.stamp_ns, imu.quat_xyzw, imu.gyro_rad_s)

    def fast_error_deg(quat):
        # The simulated fusion also has a slow tilt bias (kept by the smoother): compare the
        # part of the error that varies faster than ~1 s.
        e = (Rotation.from_quat(quat) * R_true.inv()).as_rotvec()
        e = e - gaussian_filter1d(e, FS, axis=0, mode="nearest")
        return np.degrees(np.linalg.norm(e, axis=1))

    raw, sm = fast_error_deg(imu.quat_xyzw), fast_error_deg(qs)
    assert np.median(sm) < 0.35 * np.median(raw), (np.median(sm), np.median(raw))
    assert np.percentile(sm, 95) < 0.35 * np.percentile(raw, 95)
    # The slow part (tilt bias) is untouched: whole errors agree on average.
    d = np.degrees((Rotation.from_quat(qs) * Rotation.from_quat(imu.quat_xyzw).inv()).magnitude())
    assert np.median(d) < 0.6


def test_smooth_if_consistent_keeps_a_matching_gyro_and_rejects_a_wrong_one():
    from vdga.geometry import smooth_if_consistent

    t_ns, q, gyro, R_true = synthetic(duration_s=30.0, seed=3)
    q_s, change = smooth_if_consistent(t_ns, q, gyro)
    assert q_s is not None and change < 1.0
    good = np.all(np.isfinite(q_s), axis=1)
    err_raw = np.degrees((Rotation.from_quat(q[good]) * R_true[good].inv()).magnitude())
    err_s = np.degrees((Rotation.from_quat(q_s[good]) * R_true[good].inv()).magnitude())
    assert np.median(err_s) < 0.5 * np.median(err_raw)
    # A gyro in another frame (axes swapped) does not describe this orientation's motion.
    q_bad, change_bad = smooth_if_consistent(t_ns, q, gyro[:, [2, 0, 1]])
    assert q_bad is None and change_bad > 1.5


def test_bias_step_blockwise_equals_one_least_squares(monkeypatch):
    """The gyro-bias step solved block by block (QR of a running triangle) equals one dense
    least-squares solve of the whole (3 M, 6) system."""
    rng = np.random.default_rng(2)
    m = 2500
    Q = Rotation.from_rotvec(np.cumsum(0.02 * rng.standard_normal((m, 3)), axis=0))
    dt = np.full(m - 1, 0.01)
    r = 0.01 * rng.standard_normal((m, 3))
    A = np.concatenate([np.zeros((1, 3, 3)), np.cumsum(Q[:-1].as_matrix() * dt[:, None, None], 0)])
    M = np.concatenate([np.tile(np.eye(3), (m, 1)), A.reshape(-1, 3)], axis=1)
    want = np.linalg.lstsq(M, -r.reshape(-1), rcond=None)[0]
    monkeypatch.setattr(_smooth, "_BIAS_BLOCK", 700)  # several blocks, a short last one
    np.testing.assert_allclose(_smooth._bias_step(Q, dt, r), want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize("window_s", [20.0, np.inf])
def test_long_window_by_blocks_equals_one_block(monkeypatch, window_s):
    """The long-window smoother's passes block by block (gyro integration with a carried
    rotation, mean and residuals accumulated) give the result of one block, with a gap."""
    t, q, w, _ = synthetic(duration_s=60.0, seed=3)
    t = t.copy()
    t[3000:] += 300_000_000  # a gap: two segments
    monkeypatch.setattr(_smooth, "_BLOCK", 10**9)
    whole = GyroOrientationSmoother(window_s=window_s, gyro_bias="fit").fit(t, q, w)
    monkeypatch.setattr(_smooth, "_BLOCK", 700)
    blocks = GyroOrientationSmoother(window_s=window_s, gyro_bias="fit").fit(t, q, w)
    assert whole.n_segments_ == 2 and whole.correction_rms_deg_ > 0.05
    d = Rotation.from_quat(whole.quat_xyzw_) * Rotation.from_quat(blocks.quat_xyzw_).inv()
    assert np.degrees(d.magnitude()).max() < 1e-9
    np.testing.assert_allclose(blocks.gyro_bias_rad_s_, whole.gyro_bias_rad_s_, atol=1e-12)
    np.testing.assert_array_equal(blocks.smoothed_, whole.smoothed_)
