"""The compact ROS1 index (vdga.io._rosbag1) reads exactly what rosbags' own reader reads."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.rosbag1 import Reader, Writer
from rosbags.typesys import Stores, get_typestore

from vdga._errors import RecordingError
from vdga.io import open_recording
from vdga.io._rosbag1 import CompactReader1


@pytest.fixture(scope="module")
def bag(tmp_path_factory):
    """Three topics over many small chunks, with equal stamps across topics, a topic whose
    stamps go back in time, and a topic with no message."""
    path = tmp_path_factory.mktemp("bag") / "mixed.bag"
    ts = get_typestore(Stores.ROS1_NOETIC)
    Float32 = ts.types["std_msgs/msg/Float32"]
    rng = np.random.default_rng(0)
    with Writer(path) as w:
        w.chunk_threshold = 600  # a few dozen messages per chunk
        conns = [
            w.add_connection(t, "std_msgs/msg/Float32", typestore=ts) for t in ("/a", "/b", "/c")
        ]
        w.add_connection("/empty", "std_msgs/msg/Float32", typestore=ts)
        for i in range(3000):
            k = int(rng.integers(3))
            stamp = 1_000_000_000 + 10_000_000 * (i // 3)  # ties across topics
            if k == 2 and i % 7 == 0:
                stamp -= 50_000_000  # /c sometimes late (out of order in the file)
            w.write(conns[k], stamp, ts.serialize_ros1(Float32(float(i)), Float32.__msgtype__))
    return path


def _read(reader_cls, path, topics=None, **kw):
    with reader_cls(path) as r:
        conns = [c for c in r.connections if topics is None or c.topic in topics]
        counts = {c.topic: c.msgcount for c in r.connections}
        msgs = [(c.topic, t, bytes(d)) for c, t, d in r.messages(connections=conns, **kw)]
        return counts, msgs, r.message_count, r.start_time, r.end_time


@pytest.mark.parametrize(
    ("topics", "kw"),
    [
        (None, {}),
        ({"/c", "/a"}, {}),
        ({"/b"}, {}),
        (None, {"start": 1_500_000_000, "stop": 2_000_000_000}),
    ],
)
def test_same_messages_in_the_same_order_as_rosbags(bag, topics, kw):
    want = _read(Reader, bag, topics, **kw)
    got = _read(CompactReader1, bag, topics, **kw)
    assert len(want[1]) > 100
    assert got == want


def test_chunk_summary_keeps_rosbags_topic_counts_and_times(bag):
    """The per-chunk records are folded into one summary after open: the topic counts and
    the first/last times rosbags derives from them are unchanged."""
    got, want = {}, {}
    for cls, out in ((Reader, want), (CompactReader1, got)):
        with cls(bag) as r:
            out["topics"] = {t: i.msgcount for t, i in r.topics.items()}
            out["times"] = (r.start_time, r.end_time, r.duration, r.message_count)
            out["chunks"] = len(r.chunk_infos)
    assert want["chunks"] > 20 and got["chunks"] == 1
    assert got["topics"] == want["topics"] and got["times"] == want["times"]


def test_release_index_keeps_the_other_topics_and_refuses_the_released(bag):
    with open_recording(bag) as rec:
        before = [(t, n) for t, n, _ in rec.messages(["/b"])]
        counts = dict(rec.topics)
        rec.release_index({"/b"})
        reader = rec._reader.readers[0]
        kept = {c.id for c in reader.connections if c.topic == "/b"}
        assert all(v[0].size == 0 for k, v in reader._idx.items() if k not in kept)
        assert [(t, n) for t, n, _ in rec.messages(["/b"])] == before
        assert rec.topics == counts
        with pytest.raises(RecordingError, match="released"):
            next(rec.messages(["/a"]))


def test_open_recording_uses_the_compact_index(bag):
    with open_recording(bag) as rec:
        assert type(rec._reader.readers[0]) is CompactReader1
        assert rec.topics["/a"][1] + rec.topics["/b"][1] + rec.topics["/c"][1] == 3000
        assert rec.topics["/empty"][1] == 0
        assert sum(1 for _ in rec.messages(["/a", "/b", "/c"])) == 3000


def test_read_truth_selected_fields(sim_walk_level):
    """read_truth(kinds) returns the same arrays as a full read for the fields asked for, and
    None for the others."""
    path, _ = sim_walk_level
    with open_recording(path) as rec:
        full = rec.read_truth()
        part = rec.read_truth({"camera_pose", "heel_strike_ns", "ground_visible"})
    assert part.imu_pose is None and part.gait_phase is None and part.ground_plane is None
    assert full.imu_pose is not None and full.heel_strike_ns.size > 0
    np.testing.assert_array_equal(part.heel_strike_ns, full.heel_strike_ns)
    for name in ("camera_pose", "ground_visible"):
        a, b = getattr(part, name), getattr(full, name)
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
        assert a[1].dtype == b[1].dtype


def _all_read(path):
    with open_recording(path) as rec:
        reader = type(rec._reader.readers[0])
        topics = {t: c for t, (_, c) in rec.topics.items()}
        msgs = [(t, ns, m.data) for t, ns, m in rec.messages(["/a", "/b", "/c", "/empty"])]
        window = (rec.start_ns, rec.end_ns, rec.message_count)
    return reader, topics, msgs, window


@pytest.mark.parametrize("version", [(0, 10), (0, 12), (1, 0), ()])
def test_another_rosbags_version_falls_back_to_the_stock_reader(bag, monkeypatch, version):
    """Outside the tested rosbags series the compact index is not used, and rosbags' own
    reader gives the same counts and messages in the same order."""
    from vdga.io import _rosbag1

    compact = _all_read(bag)
    assert compact[0] is CompactReader1
    monkeypatch.setattr(_rosbag1, "_rosbags_version", lambda: version)
    assert not _rosbag1.compact_index_supported()
    stock = _all_read(bag)
    assert stock[0] is Reader
    assert len(compact[2]) == 3000
    assert stock[1:] == compact[1:]


def test_the_installed_rosbags_is_the_tested_series():
    """pyproject pins rosbags to the series the compact index copies; a mismatch here means
    the pin and TESTED_ROSBAGS disagree (and every ROS1 read silently takes the fallback)."""
    from vdga.io import _rosbag1

    assert _rosbag1._rosbags_version() == _rosbag1.TESTED_ROSBAGS
    assert _rosbag1.compact_index_supported()


@pytest.mark.parametrize("block", [1, 3, 7, 64])
def test_blockwise_merge_is_the_stable_sort_of_the_concatenation(block):
    """Merging block by block (memory of a block) gives heapq.merge's order, ties included."""
    from vdga.io._rosbag1 import _merged

    rng = np.random.default_rng(block)
    cols = []
    for n in (200, 0, 57, 300):
        t = np.sort(rng.integers(0, 80, n)).astype(np.int64)  # many equal stamps
        cols.append((t, rng.integers(0, 9, n).astype(np.int32), np.arange(n, dtype=np.uint32)))
    cols.append((np.full(20, 40, np.int64), np.zeros(20, np.int32), np.arange(20, dtype=np.uint32)))
    t_all = np.concatenate([c[0] for c in cols])
    order = np.argsort(t_all, kind="stable")
    want = [np.concatenate([c[k] for c in cols])[order] for k in range(3)]
    blocks = list(_merged(cols, block))
    got = [np.concatenate([b[k] for b in blocks]) for k in range(3)]
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
    assert len(blocks) > 1
