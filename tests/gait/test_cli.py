import csv
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from tests.gait._synth import synth_walk
from vdga.cli import main
from vdga.geometry import MountCalibration


def _write_recording(path, walk):
    from vdga.io import RecordingWriter

    events = []
    for i, t in enumerate(walk.stamp_ns.tolist()):
        events.append((t, 0, i))
    for i, t in enumerate(walk.fsr_stamp_ns.tolist()):
        events.append((t, 1, i))
    for t in walk.truth_heel_strike_ns.tolist():
        events.append((t, 2, 0))
    events.sort()
    with RecordingWriter(path) as w:
        for t, kind, i in events:
            if kind == 0:
                w.write_imu(t, walk.quat_xyzw[i], walk.gyro_rad_s[i], walk.accel_m_s2[i])
                w.write_truth_gait_phase(t, float(walk.truth_phase[i]))
            elif kind == 1:
                w.write_heel_pressure(t, float(walk.fsr_v[i]))
            else:
                w.write_truth_heel_strike(t)


def _write_ground_csv(path, walk):
    g = walk.ground
    # identity mount: n_W = R_WS(t) n_C
    k = np.clip(np.searchsorted(walk.stamp_ns, g.stamp_ns), 0, walk.stamp_ns.size - 1)
    n_w = Rotation.from_quat(walk.quat_xyzw[k]).apply(g.normal_c)
    with open(path, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(["t", "stamp_ns", "status", "nx", "ny", "nz", "height"])
        for j in range(g.stamp_ns.size):
            status = "no_plane" if j % 40 == 7 else "ok"
            wr.writerow([0.0, int(g.stamp_ns[j]), status, *n_w[j].tolist(), float(g.height_m[j])])


@pytest.fixture(scope="module")
def recs(tmp_path_factory):
    from vdga.io import write_mount

    d = tmp_path_factory.mktemp("gaitcli")
    out = {}
    for name, seed, cad in [("a", 21, 0.95), ("b", 22, 1.05), ("c", 23, 1.0)]:
        w = synth_walk(duration_s=25.0, seed=seed, cadence_hz=cad)
        _write_recording(d / f"{name}.bag", w)
        _write_ground_csv(d / f"{name}.ground.csv", w)
        out[name] = d / f"{name}.bag"
    write_mount(d / "mount.yaml", MountCalibration())
    out["dir"] = d
    return out


def _run(args, capsys):
    try:
        main([str(a) for a in args])
        code = 0
    except SystemExit as exc:
        code = exc.code or 0
    cap = capsys.readouterr()
    return code, cap.out, cap.err


def test_fit_and_eval_imu_thesis_and_honest(recs, capsys, tmp_path):
    model = tmp_path / "imu.json"
    code, out, err = _run(
        [
            "gait",
            "fit",
            recs["a"],
            recs["b"],
            "--features",
            "imu",
            "--estimator",
            "thesis",
            "-o",
            model,
        ],
        capsys,
    )
    assert code == 0, err
    assert model.exists() and "phase model" in out
    code, out, err = _run(["gait", "eval", recs["c"], "--model", model, "--json"], capsys)
    assert code == 0, err
    d = json.loads(out)
    assert d["mode"].startswith("saved model")
    assert 0 < d["errors_percent"]["rmse"] < 20
    assert d["strike_timing_ms"]["n_missed"] == 0
    code, out, err = _run(
        ["gait", "eval", recs["a"], recs["b"], "--model", model, "--protocol", "thesis"], capsys
    )
    assert code == 0, err
    assert "dissertation" in out and "thesis protocol" in out


@pytest.mark.parametrize(
    ("estimator", "group"), [("causal", "ground_normal"), ("general", "ground_normal_g")]
)
def test_ground_model_from_ground_csv(recs, capsys, tmp_path, estimator, group):
    d = recs["dir"]
    model = tmp_path / "xb.json"
    code, out, err = _run(
        ["gait", "fit", recs["a"], recs["b"], "--features", "imu+ground", "--mount", d / "mount.yaml",
         "--ground-csv", d / "a.ground.csv", "--ground-csv", d / "b.ground.csv", "--fsr-threshold", "auto",
         "--estimator", estimator, "-o", model],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    saved = json.loads(model.read_text())
    assert saved["fsr_threshold"] == "auto" and group in saved["features"]["groups"]
    fig = tmp_path / "fig29.png"
    code, out, err = _run(
        ["gait", "eval", recs["c"], "--model", model, "--mount", d / "mount.yaml",
         "--ground-csv", d / "c.ground.csv", "--figure", fig, "--json"],
        capsys,
    )  # fmt: skip
    assert code == 0, err
    r = json.loads(out)
    assert r["errors_percent"]["rmse"] < 5 and r["errors_percent"]["within_10"] > 95
    assert fig.stat().st_size > 1000
    assert set(r["strike_prediction_ms"]) == {"0.1", "0.3", "0.5"}


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--fsr-threshold", "abc"], "FSR threshold"),
        (["--estimator", "magic"], "--estimator"),
        (["--features", "imu+ground"], "mount"),
    ],
)
def test_bad_arguments_are_one_line_errors(recs, capsys, tmp_path, extra, match):
    args = ["gait", "fit", recs["a"], "-o", tmp_path / "m.json"]
    if "--features" not in extra:
        args += ["--features", "imu"]
    code, _, err = _run(args + extra, capsys)
    assert code == 1
    assert err.startswith("vdga: error:") and match in err and len(err.strip().splitlines()) == 1


def test_eval_missing_model_and_recording(recs, capsys, tmp_path):
    code, _, err = _run(["gait", "eval", recs["a"], "--model", tmp_path / "none.json"], capsys)
    assert code == 1 and "no such model" in err
    code, _, err = _run(
        ["gait", "eval", tmp_path / "none.bag", "--model", tmp_path / "x.json"], capsys
    )
    assert code == 1 and "no such recording" in err


def test_default_estimator_is_the_general_walk_frame_model(recs, capsys, tmp_path):
    model = tmp_path / "general.json"
    code, out, err = _run(
        ["gait", "fit", recs["a"], recs["b"], "--features", "imu", "-o", model, "--json"], capsys
    )
    assert code == 0, err
    d = json.loads(model.read_text())
    assert d["regressor"]["kind"] == "trees" and d["tracker"] is not None
    assert d["features"]["name"] == "inv+inv_norm+inv_up+lags"
    code, out, err = _run(["gait", "eval", recs["c"], "--model", model, "--json"], capsys)
    assert code == 0, err
    assert 0 < json.loads(out)["errors_percent"]["rmse"] < 10
