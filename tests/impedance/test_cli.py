"""`vdga impedance` commands: round trips through files with known impedance, one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vdga.cli import main


def _run(capsys, *args):
    # typer's standalone mode ends even a successful command with SystemExit(0).
    with pytest.raises(SystemExit) as exc:
        main(list(args))
    cap = capsys.readouterr()
    assert exc.value.code in (0, None), cap.err
    return cap


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
@pytest.mark.parametrize("model", ["parametric", "irf"])
def test_simulate_then_fit_recovers_k(tmp_path, capsys, suffix, model):
    path = tmp_path / f"sim{suffix}"
    _run(capsys, "impedance", "simulate", str(path), "--stiffness", "90", "--duration-s", "8")
    out = _run(capsys, "impedance", "fit", str(path), "--model", model, "--json").out
    res = json.loads(out)
    assert res["samples"] == 8000
    assert res["rate_hz"] == pytest.approx(1000.0)
    assert res["stiffness_nm_per_rad"] == pytest.approx(90.0, rel=0.02)
    assert res["vaf_percent"] > 95.0


def test_fit_window_and_explicit_keys(tmp_path, capsys):
    path = tmp_path / "rec.npz"
    rng = np.random.default_rng(0)
    q = np.repeat(rng.uniform(-0.02, 0.02, 400), 25)  # 10 s of held levels at 1 kHz
    from scipy.signal import savgol_filter

    q = savgol_filter(q, 51, 3)
    np.savez(path, pos=q, tq=-70.0 * q)
    out = _run(capsys, "impedance", "fit", str(path), "--angle-key", "pos", "--torque-key",
               "tq", "--rate-hz", "1000", "--start-s", "2", "--duration-s", "5", "--json").out  # fmt: skip
    res = json.loads(out)
    assert res["samples"] == 5000
    assert res["stiffness_nm_per_rad"] == pytest.approx(-70.0, rel=1e-3)


def test_tv_recovers_profile(tmp_path, capsys):
    path = tmp_path / "ens.npz"
    _run(capsys, "impedance", "simulate", str(path), "--trials", "30", "--rate-hz", "500")
    res = json.loads(_run(capsys, "impedance", "tv", str(path), "--json").out)
    with np.load(path, allow_pickle=False) as d:
        truth = d["true_stiffness_nm_per_rad"]
    idx = np.round(np.asarray(res["time_s"]) * 500).astype(int)
    err = np.asarray(res["stiffness_nm_per_rad"])[1:-1] - truth[idx][1:-1]
    assert np.sqrt(np.mean(err**2)) < 0.05 * truth.max()


def _bad_csv(tmp_path):
    p = tmp_path / "bad.csv"
    p.write_text("t,angle_rad,torque_nm\n0,1,2\n0.001,nan,3\n")
    return p


@pytest.mark.parametrize(
    "make, extra, match",
    [
        (lambda tp: tp / "missing.npz", [], "no such file"),
        (lambda tp: (tp / "x.txt").write_text("1") and tp / "x.txt", [], "expected a .npz"),
        (_bad_csv, [], "non-finite"),
        (_bad_csv, ["--angle-key", "ankle"], "no array 'ankle'"),
        (_bad_csv, ["--model", "arx"], "--model must be"),
    ],
)
def test_errors_are_one_line_exit_1(tmp_path, capsys, make, extra, match):
    path = make(tmp_path)
    with pytest.raises(SystemExit) as exc:
        main(["impedance", "fit", str(path), *extra])
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip().splitlines()
    # Only the status line ("fitting ...") may precede the single error line.
    assert [line for line in err if line.startswith("vdga: error:")] == err[-1:]
    assert len(err) <= 2
    assert match in err[-1]


def test_help_has_example(capsys):
    with pytest.raises(SystemExit):
        main(["impedance", "fit", "--help"])
    assert "Example: vdga impedance fit" in capsys.readouterr().out
