"""TiltBiasCorrector against known truth: synthetic IMU with a known tilt and accelerometer
bias, and short simulated walks (truth: ``/truth/imu_pose``)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests._contract import EstimatorContract
from vdga._errors import InputError
from vdga.conventions import GRAVITY_M_S2
from vdga.geometry import TiltBiasCorrector

EZ = np.array([0.0, 0.0, 1.0])
TRUE_BIAS = np.array([0.06, -0.05, 0.08])


def inclination_err_deg(quat_xyzw: np.ndarray, R_true: Rotation) -> np.ndarray:
    """Angle between the measured and the true gravity direction in S, degrees (N,)."""
    g1 = Rotation.from_quat(quat_xyzw).inv().apply(EZ)
    g2 = R_true.inv().apply(EZ)
    return np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", g1, g2), -1.0, 1.0)))


def true_tilt(t_s: np.ndarray) -> np.ndarray:
    """Known slowly varying tilt (rotation vector about world x, y), rad (N, 2)."""
    return np.radians(
        np.column_stack(
            [
                2.5 + 1.5 * np.sin(2 * np.pi * t_s / 47.0),
                -2.0 + 2.0 * np.cos(2 * np.pi * t_s / 31.0),
            ]
        )
    )


def synthetic_imu(duration_s=60.0, turning=True, seed=0):
    """A shank-like IMU: 1 Hz sagittal swing of +-35 deg, a walking heading that turns (or
    not), periodic world accelerations with zero mean; accelerometer bias TRUE_BIAS and noise;
    orientation with the known tilt and 0.3 deg noise."""
    rng = np.random.default_rng(seed)
    fs = 100.0
    t = np.arange(0.0, duration_s, 1.0 / fs)
    f = 1.0 + 0.05 * np.sin(2 * np.pi * t / 23.0)
    phase = 2 * np.pi * np.cumsum(f) / fs
    pitch = np.radians(35.0) * np.sin(phase) + np.radians(10.0) * np.sin(2 * phase + 0.4)
    heading = 0.15 * t + 0.5 * np.sin(2 * np.pi * t / 17.0) if turning else np.zeros_like(t)
    R_true = Rotation.from_euler("zy", np.column_stack([heading, pitch]))
    # Periodic (stride-frequency) world acceleration: its whole-stride mean is zero.
    acc_w = np.column_stack(
        [8.0 * np.sin(phase + 0.3), 2.0 * np.sin(phase), 6.0 * np.sin(2 * phase)]
    )
    f_s = R_true.inv().apply(acc_w + GRAVITY_M_S2 * EZ) + TRUE_BIAS
    f_s += rng.normal(0.0, 0.08, f_s.shape)
    tilt = true_tilt(t)
    noise = Rotation.from_rotvec(rng.normal(0.0, np.radians(0.3), (t.size, 3)))
    R_meas = Rotation.from_rotvec(np.column_stack([tilt, np.zeros(t.size)])) * R_true * noise
    stamp_ns = (1_000_000_000 + np.round(t * 1e9)).astype(np.int64)
    return stamp_ns, R_meas.as_quat(), f_s, R_true, tilt


@pytest.fixture(scope="module")
def synth():
    return synthetic_imu()


class TestTiltBiasCorrector(EstimatorContract):
    estimator_class = TiltBiasCorrector

    def run_action(self, est):
        t, q, a, _, _ = synthetic_imu(duration_s=12.0)
        return est.fit(t, q, a)

    def test_recovers_known_tilt_exactly_without_accel_bias(self, synth):
        t, q, a, R_true, tilt = synth
        est = TiltBiasCorrector(accel_bias_prior=None).fit(t, q, a - TRUE_BIAS)
        inner = slice(300, -300)  # the series' first/last 3 s see half the low-pass
        err = np.degrees(np.linalg.norm(est.tilt_at(t) - tilt, axis=1))[inner]
        assert np.median(err) < 0.15, np.median(err)
        assert np.percentile(err, 95) < 0.3
        raw = inclination_err_deg(q, R_true)
        fixed = inclination_err_deg(est.correct(t, q), R_true)
        assert np.median(raw) > 2.0
        # 0.3 deg orientation noise per axis sets a ~0.35 deg median floor.
        assert np.median(fixed[inner]) < 0.45
        assert est.tilt_rms_deg_ > 2.0 and est.n_samples_ == t.size
        assert np.all(est.accel_bias_m_s2_ == 0.0)

    def test_known_tilt_with_accel_bias(self, synth):
        """With a 0.11 m/s^2 accelerometer bias (not removed) the tilt is still recovered to
        about the bias' own angle (0.11 / g = 0.6 deg): the bias is only separable from a
        tilt that varies as slowly as the heading turns."""
        t, q, a, _, tilt = synth
        for prior in (1.0, None):
            est = TiltBiasCorrector(accel_bias_prior=prior).fit(t, q, a)
            err = np.degrees(np.linalg.norm(est.tilt_at(t) - tilt, axis=1))[300:-300]
            assert np.median(err) < 0.7, (prior, np.median(err))
            assert np.percentile(err, 95) < 1.0
            assert np.linalg.norm(est.accel_bias_m_s2_) < 0.2

    def test_correction_is_a_pure_tilt_yaw_untouched(self, synth):
        t, q, a, _, _ = synth
        est = TiltBiasCorrector().fit(t[:2000], q[:2000], a[:2000])
        q_c = est.correct(t[:2000], q[:2000])
        dR = (Rotation.from_quat(q_c) * Rotation.from_quat(q[:2000]).inv()).as_rotvec()
        assert np.max(np.abs(dR[:, 2])) < 1e-9
        assert np.degrees(np.max(np.linalg.norm(dR, axis=1))) > 1.0

    def test_without_bias_estimation_bias_is_zero(self, synth):
        t, q, a, _, tilt = synth
        est = TiltBiasCorrector(accel_bias_prior=None).fit(t[:3000], q[:3000], a[:3000])
        assert np.all(est.accel_bias_m_s2_ == 0.0)
        err = np.degrees(np.linalg.norm(est.tilt_at(t[:3000]) - tilt[:3000], axis=1))
        assert np.median(err[300:-300]) < 0.6  # the bias (~0.1 m/s^2) costs ~0.5 deg

    def test_causal_uses_no_future_samples(self, synth):
        t, q, a, R_true, _ = synth
        n = 2500
        kw = dict(causal=True, update_s=2.0, history_s=12.0)
        full = TiltBiasCorrector(**kw).fit(t[:n], q[:n], a[:n])
        part = TiltBiasCorrector(**kw).fit(t[: n - 600], q[: n - 600], a[: n - 600])
        probe = t[: n - 700]
        np.testing.assert_allclose(full.tilt_at(probe), part.tilt_at(probe), atol=1e-12)
        fixed = inclination_err_deg(full.correct(t[:n], q[:n]), R_true[:n])
        assert np.median(fixed[600:]) < np.median(inclination_err_deg(q[:n], R_true[:n])) / 2

    @pytest.mark.parametrize(
        ("kwargs", "data", "match"),
        [
            ({}, "short", "too short"),
            ({}, "few", "at least 10"),
            ({}, "float_stamps", "integer nanoseconds"),
            ({}, "bad_accel_shape", r"accelerations \(N, 3\)"),
            ({"lowpass_sigma_s": 0.0}, "ok", "lowpass_sigma_s must be a positive"),
            ({"knot_spacing_s": float("nan")}, "ok", "knot_spacing_s must be a positive"),
            ({"smoothness": -1.0}, "ok", "smoothness must be >= 0"),
            ({"accel_bias_prior": 0.0}, "ok", "accel_bias_prior must be > 0 or None"),
        ],
    )
    def test_bad_inputs_raise(self, kwargs, data, match):
        t, q, a, _, _ = synthetic_imu(duration_s=6.0)
        if data == "short":
            t, q, a = t[:200], q[:200], a[:200]
        elif data == "few":
            t, q, a = t[:5], q[:5], a[:5]
        elif data == "float_stamps":
            t = t.astype(float)
        elif data == "bad_accel_shape":
            a = a[:, :2]
        with pytest.raises(InputError, match=match):
            TiltBiasCorrector(**kwargs).fit(t, q, a)

    def test_correct_before_fit_and_bad_quaternions(self, synth):
        from sklearn.exceptions import NotFittedError

        t, q, a, _, _ = synth
        with pytest.raises(NotFittedError):
            TiltBiasCorrector().correct(t, q)
        est = TiltBiasCorrector().fit(t[:1000], q[:1000], a[:1000])
        bad = q[:10].copy()
        bad[3] = np.nan
        with pytest.raises(InputError, match="finite and nonzero"):
            est.correct(t[:10], bad)

    def test_non_finite_rows_are_dropped(self, synth):
        t, q, a, _, _ = synth
        a2 = a[:1500].copy()
        a2[100:110] = np.nan
        est = TiltBiasCorrector().fit(t[:1500], q[:1500], a2)
        assert est.n_samples_ == 1490


def _walk_truth(path):
    from vdga.io import open_recording

    with open_recording(path) as rec:
        imu = rec.read_imu()
        truth = rec.read_truth()
    st, T = truth.imu_pose
    idx = np.clip(np.searchsorted(st, imu.stamp_ns), 0, len(st) - 1)
    return imu, Rotation.from_matrix(T[idx, :3, :3])


@pytest.mark.parametrize("walk", ["sim_walk_level", "sim_walk_ramp"])
def test_short_simulated_walk_recording(walk, request):
    """A 5 s simulated recording (read through vdga.io; the truth is /truth/imu_pose): even
    with only ~5 strides (the ends see half a low-pass) the inclination error falls."""
    path, _ = request.getfixturevalue(walk)
    imu, R_true = _walk_truth(path)
    est = TiltBiasCorrector().fit(imu.stamp_ns, imu.quat_xyzw, imu.accel_m_s2)
    raw = inclination_err_deg(imu.quat_xyzw, R_true)
    fixed = inclination_err_deg(est.correct(imu.stamp_ns, imu.quat_xyzw), R_true)
    assert np.median(raw) > 1.5, np.median(raw)
    assert np.median(fixed) < 0.75 * np.median(raw), (np.median(raw), np.median(fixed))


@pytest.mark.parametrize("terrain", ["level", "ramp:6"])
def test_simulated_walk_30s(terrain):
    """30 s simulated walks (IMU only, in memory), level and onto/along a 6 deg ramp (the
    ramp's slope must survive: the truth is on the ramp): the corrected inclination error
    drops from ~2.6 deg to under 1 deg (median), centred; the causal variant halves it."""
    from vdga.sim import WalkConfig, WalkSimulator

    sim = WalkSimulator(WalkConfig(terrain=terrain, duration_s=30.0, seed=3))
    ws = list(sim.windows(render=False))
    t = np.concatenate([w.imu_stamp_ns for w in ws])
    q = np.concatenate([w.quat_xyzw for w in ws])
    a = np.concatenate([w.accel_m_s2 for w in ws])
    R_true = Rotation.from_matrix(np.concatenate([w.T_world_imu for w in ws])[:, :3, :3])
    raw = inclination_err_deg(q, R_true)
    fixed = inclination_err_deg(TiltBiasCorrector().fit(t, q, a).correct(t, q), R_true)
    live = inclination_err_deg(TiltBiasCorrector(causal=True).fit(t, q, a).correct(t, q), R_true)
    assert np.median(raw) > 2.0
    assert np.median(fixed) < 1.0 and np.median(fixed) < 0.4 * np.median(raw)
    assert np.median(live) < 0.7 * np.median(raw)


@pytest.mark.parametrize("stride", [True, False])
def test_filtered_basis_windowed_equals_whole_series_filter(stride):
    """The sparse, window-by-window filtered knot basis equals the whole-series filter of the
    dense basis (what the fit used before; the FFT's rounding aside) and is zero elsewhere."""
    from vdga.geometry import _tilt

    rng = np.random.default_rng(4)
    fs, n = 100.0, 30000
    t_s = np.arange(n) / fs
    knots = np.linspace(0.0, t_s[-1], int(np.ceil(t_s[-1] / 5.0)) + 1)
    half = 0.5 * fs * (1.0 + 0.3 * rng.random(n)) if stride else None
    sig = 2.0 * fs
    dense = _tilt._hat_basis(t_s, knots)
    if stride:
        dense = _tilt._stride_mean(dense, half)
    dense = _tilt._lowpass(dense, sig)[::10]
    sparse = _tilt._filtered_hat_basis(t_s, knots, half, sig, 10)
    assert sparse.shape == dense.shape
    assert sparse.nnz < 0.5 * dense.size  # banded, not dense
    np.testing.assert_allclose(sparse.toarray(), dense, rtol=0, atol=1e-12)


@pytest.mark.parametrize("kw", [{}, {"stride_average": False}, {"accel_bias_prior": None}])
def test_fit_by_sample_blocks_equals_one_block(monkeypatch, kw):
    """The fit's equations formed block by block of samples (each block with the filter's
    margin) give the tilt and bias of one block over the whole series."""
    from vdga.geometry import _tilt

    t, q, a, _, _ = synthetic_imu(duration_s=90.0)
    monkeypatch.setattr(_tilt, "_SAMPLE_BLOCK", 10**9)
    whole = TiltBiasCorrector(**kw).fit(t, q, a)
    monkeypatch.setattr(_tilt, "_SAMPLE_BLOCK", 1000)  # 9 blocks, each much smaller than its margin
    blocks = TiltBiasCorrector(**kw).fit(t, q, a)
    assert np.degrees(np.abs(whole.tilt_rad_).max()) > 0.5  # a real tilt was fitted
    np.testing.assert_allclose(blocks.tilt_rad_, whole.tilt_rad_, rtol=0, atol=1e-10)
    np.testing.assert_allclose(blocks.accel_bias_m_s2_, whole.accel_bias_m_s2_, atol=1e-10)


def test_sparse_normal_solve_matches_dense_and_falls_back_when_singular():
    """The fit's sparse solve gives the dense solution, and numpy's minimum-norm
    least-squares answer when the system is singular (no equation pins some unknowns)."""
    from scipy import sparse

    from vdga.geometry._tilt import _solve_normal

    rng = np.random.default_rng(3)
    A = rng.normal(size=(40, 12))
    G = A.T @ A + 0.1 * np.eye(12)
    rhs = rng.normal(size=12)
    np.testing.assert_allclose(
        _solve_normal(sparse.csc_matrix(G), rhs), np.linalg.solve(G, rhs), rtol=1e-10
    )
    G_sing = G.copy()
    G_sing[:, 5] = G_sing[5, :] = 0.0  # unknown 5 is in no equation
    x = _solve_normal(sparse.csc_matrix(G_sing), rhs)
    np.testing.assert_allclose(x, np.linalg.lstsq(G_sing, rhs, rcond=None)[0], atol=1e-10)
    assert np.all(np.isfinite(x))
