"""Long recordings in time segments: the column files, the segment plan, and the tilt
correction of a simulated biased IMU done a segment at a time."""

from __future__ import annotations

import csv
import dataclasses
import itertools

import numpy as np
import pytest

from tests.pipeline._make import Walk
from vdga.pipeline._segments import core_mask, plan_segments, row_edges, stream_ranges
from vdga.pipeline._spill import SpillColumns

SPEC = {"t": (np.int64, ()), "q": (np.float64, (4,))}


def _rows(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return np.cumsum(rng.integers(1, 5, n)).astype(np.int64), rng.normal(size=(n, 4))


@pytest.mark.parametrize("n", [0, 1, 7, 8, 9, 50])
def test_spilled_columns_read_back_exactly(tmp_path, n):
    t, q = _rows(n)
    st = SpillColumns(tmp_path / "c", SPEC, block_rows=8)
    for i in range(n // 2):
        st.append(t=t[i], q=q[i])
    st.extend(t=t[n // 2 :], q=q[n // 2 :])
    assert st.n == n
    for lo, hi in [(0, n), (3, 11), (n - 2, n + 5), (5, 2)]:
        got = st.read(lo, hi)
        a, b = max(lo, 0), max(min(hi, n), max(lo, 0))
        np.testing.assert_array_equal(got["t"], t[a:b])
        np.testing.assert_array_equal(got["q"], q[a:b])
    if n:
        assert st.last("t") == t[-1]
        for v in (t[0] - 1, t[n // 2], t[-1], t[-1] + 1):
            for side in ("left", "right"):
                assert st.searchsorted("t", v, side) == np.searchsorted(t, v, side)
    st.close()
    assert not (tmp_path / "c").exists()


def test_tail_is_the_last_rows_and_write_overwrites(tmp_path):
    t, q = _rows(29, seed=1)
    st = SpillColumns(tmp_path / "c", SPEC, block_rows=8)
    st.extend(t=t, q=q)
    tail = st.tail(["t", "q"])
    first = st.tail_first_row()
    assert first == 16  # the last written block (rows 16..23) and the 5 rows filling
    np.testing.assert_array_equal(tail["t"], t[first:])
    new = np.arange(10.0 * 4).reshape(10, 4)
    st.write("q", 12, new)  # across the file and the rows still in memory
    q2 = q.copy()
    q2[12:22] = new
    np.testing.assert_array_equal(st.column("q"), q2)
    with pytest.raises(IndexError):
        st.write("q", 25, new)
    st.close()


def test_plan_covers_every_stamp_once_and_margins_reach_out():
    assert row_edges(9000, 100.0, 90.0) == []  # 90 s of samples: one segment
    assert plan_segments([], 10.0)[0].whole
    # 95 s at 100 Hz in segments of <= 30 s: 4 of 2375 rows.
    edges_rows = row_edges(9500, 100.0, 30.0)
    assert edges_rows == [2375, 4750, 7125]
    t_rows = 1_000_000_000 + np.arange(9500) * 10_000_000
    segs = plan_segments([int(t_rows[r]) for r in edges_rows], 10.0)
    assert len(segs) == 4 and not segs[0].whole
    t = np.arange(t_rows[0] - 10**9, t_rows[-1] + 10**9, 10**7)
    owners = sum(core_mask(t, s).astype(int) for s in segs)
    assert np.all(owners == 1)
    for a, b in itertools.pairwise(segs):
        assert a.core_hi_ns == b.core_lo_ns
        assert b.lo_ns == b.core_lo_ns - 10 * 10**9 and a.hi_ns == a.core_hi_ns + 10 * 10**9


def test_stream_ranges_partition_rows_even_with_stamps_going_back():
    segs = plan_segments([25, 50, 75], 5e-9)  # 4 segments, margins of 5 ns
    assert len(segs) == 4
    t = np.array([0, 10, 20, 30, 29, 40, 60, 55, 70, 90, 99])
    ranges = stream_ranges(lambda v, side: int(np.searchsorted(t, v, side)), t.size, segs)
    cores = [c for _, c in ranges]
    assert cores[0][0] == 0 and cores[-1][1] == t.size
    assert all(a[1] == b[0] for a, b in itertools.pairwise(cores))
    for (lo, hi), (c0, c1) in ranges:
        assert max(lo, 0) <= c0 <= c1 <= hi <= t.size


def _small_sim(path, duration_s: float, seed: int):
    """A simulated hallway walk with the BNO055-like drifting tilt bias, at a small depth
    resolution so that a few minutes simulate in seconds."""
    from vdga.sim import WalkConfig, simulate_walk

    c = WalkConfig(terrain="hallway", duration_s=duration_s, seed=seed)
    depth = dataclasses.replace(
        c.depth, width=56, height=43, fx=51.25, fy=51.25, cx=28.1, cy=21.3, rate_hz=15.0,
        write_intensity=False,
    )  # fmt: skip
    return simulate_walk(path, dataclasses.replace(c, depth=depth))


def test_tilt_correction_in_segments_is_as_good_as_on_the_whole_walk(tmp_path):
    """150 s of a walk whose IMU tilt drifts by ~3 deg (40 s timescale), in three segments
    of 50 s: each segment's own fit removes the tilt about as well as the whole walk's."""
    from vdga.config import VdgaConfig
    from vdga.pipeline import PipelineConfig, process_recording

    sim = _small_sim(tmp_path / "w.bag", 150.0, seed=3)
    errs = {}
    for name, seg_s, mode in (("whole", 900.0, "centred"), ("seg", 50.0, "centred"),
                              ("raw", 50.0, "none")):  # fmt: skip
        pipe = PipelineConfig(
            rrd=False, figures=False, segment_s=seg_s, segment_margin_s=25.0, tilt_correction=mode
        )
        res = process_recording(
            tmp_path / "w.bag", tmp_path / name, mount=sim.mount,
            config=VdgaConfig().replace(pipeline=pipe),
        )  # fmt: skip
        errs[name] = res.summary["ground"]["vs_truth"]["normal_error_deg"]
        if name == "seg":
            assert res.summary["tilt_correction"]["segments"] == 3
            honest = res.summary["gait"]["self_trained_model"]["by_features"]["imu"]["honest_pct"]
            assert honest["median_abs"] < 8.0
    assert errs["whole"]["median"] < 0.5 and errs["seg"]["median"] < 0.5
    assert abs(errs["seg"]["median"] - errs["whole"]["median"]) < 0.1
    assert errs["seg"]["p95"] < 1.2
    assert errs["raw"]["median"] > 3 * errs["seg"]["median"]


@pytest.mark.parametrize(
    "walk",
    [
        Walk(duration_s=60.0, depth_until_s=25.0),  # the camera drops out after 25 s
        Walk(duration_s=60.0, imu_from_s=30.0),  # the IMU starts after 30 s
    ],
    ids=["depth-stops", "imu-late"],
)
def test_streams_missing_from_some_segments(tmp_path, walk):
    """Segments without depth frames or without IMU rows of their own: the run finishes with
    the rows, strikes and labels of the one-piece run, and a self-trained phase estimate."""
    from tests.pipeline._make import write_walk
    from vdga.config import VdgaConfig
    from vdga.pipeline import PipelineConfig, process_recording

    bag, mount = write_walk(tmp_path / "w.bag", walk)
    out = {}
    for name, seg_s in (("whole", 900.0), ("seg", 10.0)):
        pipe = PipelineConfig(rrd=False, figures=False, segment_s=seg_s, segment_margin_s=5.0)
        res = process_recording(
            bag, tmp_path / name, mount=mount, config=VdgaConfig().replace(pipeline=pipe)
        )
        with open(tmp_path / name / "gait.csv", newline="") as f:
            out[name] = (res.summary, list(csv.DictReader(f)))
    (sw, rw), (ss, rs) = out["whole"], out["seg"]
    for key in ("stamp_ns", "heel_strike", "phase_ref", "voltage"):
        assert [r[key] for r in rs] == [r[key] for r in rw]
    assert ss["gait"]["heel_strikes"] == sw["gait"]["heel_strikes"]
    model = ss["gait"]["self_trained_model"]
    assert model["by_features"]["imu"]["honest_pct"]["median_abs"] < 3.0
    labelled_after_training = [r["phase"] for r in rs if r["phase_ref"]][len(rs) // 2 :]
    assert all(p != "" for p in labelled_after_training)


def test_a_full_disk_is_one_clear_error_and_publishes_nothing(tmp_path, monkeypatch):
    """The spilled series need disk: a full disk while writing them is a VdgaError naming the
    output folder (the CLI's one line), and the output folder gets no marker or file."""
    import errno
    import os as _os

    from tests.pipeline._make import write_walk
    from vdga import VdgaError
    from vdga.config import VdgaConfig
    from vdga.pipeline import PipelineConfig, _spill, process_recording

    bag, mount = write_walk(tmp_path / "w.bag", Walk(duration_s=3.0))
    calls = []

    def full(fd, buffers, offset):
        calls.append(offset)
        raise OSError(errno.ENOSPC, _os.strerror(errno.ENOSPC))

    monkeypatch.setattr(_spill.os, "pwritev", full)
    cfg = VdgaConfig().replace(pipeline=PipelineConfig(rrd=False, figures=False))
    with pytest.raises(VdgaError, match="No space left on device") as err:
        process_recording(bag, tmp_path / "out", mount=mount, config=cfg)
    assert str(tmp_path / "out") in str(err.value) and calls
    out = tmp_path / "out"  # (a first run that failed leaves no folder at all)
    assert not out.exists()


def test_segmented_model_without_test_strides_is_reported_not_evaluated(tmp_path):
    """In segments the test part is only known at the end: a model fitted on the first
    segment that has nothing left to test on is reported (its phase is in gait.csv) as not
    evaluated; in one piece it is not fitted at all."""
    from tests.pipeline._make import write_walk
    from vdga.config import VdgaConfig
    from vdga.pipeline import PipelineConfig, process_recording

    bag, mount = write_walk(tmp_path / "w.bag", Walk(duration_s=30.0))
    res = {}
    for name, seg_s in (("whole", 900.0), ("seg", 10.0)):
        pipe = PipelineConfig(
            rrd=False, figures=False, segment_s=seg_s, segment_margin_s=5.0, train_gap_s=100.0
        )
        res[name] = process_recording(
            bag, tmp_path / name, mount=mount, config=VdgaConfig().replace(pipeline=pipe)
        ).summary
    assert "self_trained_model" not in res["whole"]["gait"]
    model = res["seg"]["gait"]["self_trained_model"]
    assert model["test_strides"] == 0 and model["phase_column"] is not None
    assert all(str(v).startswith("not computed") for v in model["by_features"].values())
    assert any("not evaluated" in s for s in res["seg"]["skipped"])
    with open(tmp_path / "seg" / "gait.csv", newline="") as f:
        assert any(r["phase"] for r in csv.DictReader(f))
