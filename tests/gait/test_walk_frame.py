"""The donning-invariant walk frame, boosted-tree phase models, and leaving people out."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.gait._synth import synth_walk
from vdga.gait import (
    GaitConfig,
    GaitWalk,
    GbmPhasorRegressor,
    GroundSeries,
    OnlinePhaseEstimator,
    TrackerConfig,
    build_features,
    evaluate_phase,
    fit_phase_model,
    load_model,
    predict_walk,
    save_model,
)

FEATS = "inv+inv_norm+inv_up+lags"


def _redon(walk: GaitWalk, rpy_deg) -> GaitWalk:
    """The same motion with the unit turned on the shank by R_SS' (S' the new sensor frame)."""
    R = Rotation.from_euler("xyz", rpy_deg, degrees=True)  # S' -> S
    q = (Rotation.from_quat(walk.quat_xyzw) * R).as_quat()
    return replace(
        walk, gyro_rad_s=R.inv().apply(walk.gyro_rad_s), accel_m_s2=R.inv().apply(walk.accel_m_s2),
        quat_xyzw=q, _cache={},
    )  # fmt: skip


def _with_world_normal(walk: GaitWalk) -> GaitWalk:
    g = walk.ground
    nw = np.tile([0.0, 0.0, 1.0], (g.stamp_ns.size, 1))
    return replace(walk, ground=GroundSeries(g.stamp_ns, g.normal_c, g.height_m, nw), _cache={})


@pytest.fixture(scope="module")
def walks():
    return [synth_walk(duration_s=20.0, seed=s, cadence_hz=0.9 + 0.1 * s) for s in range(3)]


def test_walk_frame_features_do_not_depend_on_the_donning(walks):
    w = walks[0]
    X0, names = build_features(w.stamp_ns, w.gyro_rad_s, w.accel_m_s2, quat_xyzw=w.quat_xyzw,
                               features="inv+inv_norm+inv_up")  # fmt: skip
    r = _redon(w, (8.0, -10.0, 25.0))
    X1, _ = build_features(r.stamp_ns, r.gyro_rad_s, r.accel_m_s2, quat_xyzw=r.quat_xyzw,
                           features="inv+inv_norm+inv_up")  # fmt: skip
    ok = np.all(np.isfinite(X0), axis=1)
    assert ok[:200].sum() == 0 and ok[200:].all()  # first frame after the 2 s warm-up
    np.testing.assert_allclose(X1[ok], X0[ok], atol=1e-9)
    # ... while the sensor-frame gyro changes by the rotation (tens of degrees here).
    assert np.abs(r.gyro_rad_s - w.gyro_rad_s).max() > 0.5
    # The rotation axis is the third walk-frame axis: the sagittal rate lives there.
    g = X0[ok][:, names.index("gyro_g_ml")]
    assert np.std(g) > 5 * np.std(X0[ok][:, names.index("gyro_g_fwd")])


def test_gbm_model_json_round_trip_and_online_identical(walks, tmp_path):
    model = fit_phase_model(walks[:2], features=FEATS, regressor=GbmPhasorRegressor(max_iter=40),
                            tracker=TrackerConfig())  # fmt: skip
    path = save_model(tmp_path / "m.json", model)
    assert b"pickle" not in path.read_bytes()
    loaded = load_model(path)
    a, b = predict_walk(model, walks[2]), predict_walk(loaded, walks[2])
    np.testing.assert_array_equal(a["raw_phase"], b["raw_phase"])
    np.testing.assert_array_equal(a["phase"], b["phase"])
    # Sample by sample: the same comparisons in every tree, so the same phase.
    w = walks[2]
    est = OnlinePhaseEstimator(model=loaded).reset()
    raw = np.full(w.stamp_ns.size, np.nan)
    for i, t in enumerate(w.stamp_ns):
        est.estimate(int(t), w.gyro_rad_s[i], w.accel_m_s2[i], w.quat_xyzw[i])
        raw[i] = est.raw_phase_
    np.testing.assert_allclose(raw, a["raw_phase"], atol=1e-12, equal_nan=True)


def test_ground_in_walk_frame_online_matches_batch(walks):
    tr = [_with_world_normal(w) for w in walks[:2]]
    model = fit_phase_model(tr, features=FEATS.replace("+lags", "+inv_ground+lags"),
                            regressor=GbmPhasorRegressor(max_iter=30))  # fmt: skip
    w = _with_world_normal(walks[2])
    batch = predict_walk(model, w)["raw_phase"]
    est = OnlinePhaseEstimator(model=model).reset()
    g, k = w.ground, 0
    raw = np.full(w.stamp_ns.size, np.nan)
    for i, t in enumerate(w.stamp_ns):
        while k < g.stamp_ns.size and g.stamp_ns[k] <= t:
            est.update_plane(int(g.stamp_ns[k]), g.normal_c[k], float(g.height_m[k]), g.normal_w[k])
            k += 1
        est.estimate(int(t), w.gyro_rad_s[i], w.accel_m_s2[i], w.quat_xyzw[i])
        raw[i] = est.raw_phase_
    np.testing.assert_allclose(raw, batch, atol=1e-12, equal_nan=True)
    assert np.isfinite(batch[250:]).all()


def test_future_samples_do_not_change_the_present(walks):
    model = fit_phase_model(walks[:2], features=FEATS, regressor=GbmPhasorRegressor(max_iter=30),
                            tracker=TrackerConfig())  # fmt: skip
    w = walks[2]
    full = predict_walk(model, w)
    k = 1234  # mid-block: the frame in use was fixed at the last block end
    cut = GaitWalk(w.name, w.stamp_ns[:k], w.gyro_rad_s[:k], w.accel_m_s2[:k], w.quat_xyzw[:k],
                   w.fsr_stamp_ns, w.fsr_v)  # fmt: skip
    part = predict_walk(model, cut)
    np.testing.assert_array_equal(part["phase"], full["phase"][:k])
    # A different future (the rest of the walk replaced by noise) changes nothing before k.
    rng = np.random.default_rng(0)
    alt = replace(w, gyro_rad_s=w.gyro_rad_s.copy(), accel_m_s2=w.accel_m_s2.copy(), _cache={})
    alt.gyro_rad_s[k:] = rng.normal(0, 3, alt.gyro_rad_s[k:].shape)
    alt.accel_m_s2[k:] = rng.normal(0, 30, alt.accel_m_s2[k:].shape)
    other = predict_walk(model, alt)
    np.testing.assert_array_equal(other["phase"][:k], full["phase"][:k])
    assert not np.allclose(other["raw_phase"][k + 150 :], full["raw_phase"][k + 150 :])


def _sim(subject: int, donning: int, duration_s: float) -> tuple[GaitWalk, np.ndarray]:
    from vdga.sim import draw_subject, simulate_imu_walk, subject_walk_config

    person = draw_subject(subject, population_seed=0)
    w = simulate_imu_walk(subject_walk_config(person, donning=donning, duration_s=duration_s))
    t = np.asarray(w.imu_stamp_ns, dtype=np.int64)
    walk = GaitWalk(f"s{subject}d{donning}", t, w.gyro_rad_s, w.accel_m_s2, w.quat_xyzw, t,
                    w.voltage_v, truth_phase=w.gait_phase)  # fmt: skip
    return walk, ~np.asarray(w.stopped, dtype=bool)


def test_held_out_person_re_donned():
    """Trained on 4 simulated people, tested on another person wearing the unit twice
    (two donnings) against the simulator's true phase: a CI-sized version of
    tools/eval_gait_population.py (there: 12 people, RMSE <= 4 %)."""
    train = [_sim(s, 0, 30.0)[0] for s in range(4)]
    model = fit_phase_model(train, features=FEATS, config=GaitConfig(fsr_threshold="auto"),
                            regressor=GbmPhasorRegressor(max_iter=60), tracker=TrackerConfig())  # fmt: skip
    for d in (0, 1):
        w, m = _sim(100, d, 25.0)
        pred = predict_walk(model, w)
        e, _ = evaluate_phase(w.truth_phase[m], pred["phase"][m])
        assert e.rmse < 0.07, (d, e)
        assert e.within_10 > 0.85, (d, e)
        assert e.n_missing < 0.1 * m.sum()
    assert math.isfinite(e.mean)
