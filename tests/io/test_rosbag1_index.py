"""The lazy ROS1 index (vdga.io._rosbag1) reads exactly what rosbags' own reader reads."""

from __future__ import annotations

import numpy as np
import pytest
from rosbags.rosbag1 import Reader, Writer
from rosbags.typesys import Stores, get_typestore

from vdga._errors import RecordingError
from vdga.io import RecordingWriter, open_recording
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


@pytest.fixture(scope="module")
def overlap_bag(tmp_path_factory):
    """Chunks that overlap deeply in time: stamps on a coarse grid (ties within and across
    connections and with chunk start times), a fifth of the messages written up to ~15
    chunks late, and two connections on one topic (different caller ids)."""
    path = tmp_path_factory.mktemp("bag") / "overlap.bag"
    ts = get_typestore(Stores.ROS1_NOETIC)
    Float32 = ts.types["std_msgs/msg/Float32"]
    rng = np.random.default_rng(1)
    with Writer(path) as w:
        w.chunk_threshold = 400
        conns = [
            w.add_connection("/x", "std_msgs/msg/Float32", typestore=ts, callerid="/n1"),
            w.add_connection("/x", "std_msgs/msg/Float32", typestore=ts, callerid="/n2"),
            w.add_connection("/y", "std_msgs/msg/Float32", typestore=ts),
            w.add_connection("/z", "std_msgs/msg/Float32", typestore=ts),
        ]
        for i in range(4000):
            k = int(rng.integers(4))
            stamp = 2_000_000_000 + 5_000_000 * (i // 4)
            if rng.random() < 0.2:
                stamp -= 5_000_000 * int(rng.integers(0, 60))  # written late
            w.write(conns[k], stamp, ts.serialize_ros1(Float32(float(i)), Float32.__msgtype__))
    return path


def _read(reader_cls, path, topics=None, *, reverse=False, **kw):
    with reader_cls(path) as r:
        conns = [c for c in r.connections if topics is None or c.topic in topics]
        if reverse:  # the merge's ties follow the order of the connections asked for
            conns = conns[::-1]
        counts = {c.topic: c.msgcount for c in r.connections}
        msgs = [(c.id, t, bytes(d)) for c, t, d in r.messages(connections=conns, **kw)]
        return counts, msgs, r.message_count, r.start_time, r.end_time


def _chunk_spans(path):
    """(start, end) log time of each chunk, from rosbags' own chunk infos (end exclusive)."""
    with Reader(path) as r:
        return [(c.start_time, c.end_time) for c in r.chunk_infos]


def test_the_overlap_bag_has_overlapping_chunks_and_ties_at_chunk_starts(overlap_bag):
    """The fixture does what the order tests rely on (else they would test little)."""
    spans = _chunk_spans(overlap_bag)
    starts = {s for s, _ in spans}
    deep = [sum(s2 < e1 and s1 < e2 for s2, e2 in spans) for s1, e1 in spans]
    assert len(spans) > 100 and max(deep) > 10
    _, msgs, *_ = _read(Reader, overlap_bag)
    times = [t for _, t, _ in msgs]
    assert len(times) - len(set(times)) > 1000  # ties
    assert sum(t in starts for t in times) > 200  # messages at some chunk's start time


@pytest.mark.parametrize("fixture", ["bag", "overlap_bag"])
@pytest.mark.parametrize(
    ("topics", "reverse", "kw"),
    [
        (None, False, {}),
        (None, True, {}),
        ({"/c", "/a", "/x", "/z"}, False, {}),
        ({"/b", "/x"}, True, {}),
        (None, False, {"start": 0.3, "stop": 0.4}),
        (None, True, {"start": 0.6, "stop": 0.9}),
        (None, False, {"start": 0.75}),
        (None, False, {"stop": 0.2}),
    ],
)
def test_same_messages_in_the_same_order_as_rosbags(request, fixture, topics, reverse, kw):
    """Windows are given as fractions of the recording, rounded to 5 ms (the stamps' grid)."""
    path = request.getfixturevalue(fixture)
    with Reader(path) as r:
        t0, span = r.start_time, r.duration
    kw = {k: t0 + round(f * span / 5e6) * 5_000_000 for k, f in kw.items()}
    want = _read(Reader, path, topics, reverse=reverse, **kw)
    got = _read(CompactReader1, path, topics, reverse=reverse, **kw)
    assert len(want[1]) > 100
    assert got == want


def test_duplicated_connections_are_merged_like_rosbags(overlap_bag):
    """heapq.merge over a connection asked for twice yields its messages twice."""
    out = []
    for cls in (Reader, CompactReader1):
        with cls(overlap_bag) as r:
            c = r.connections
            out.append([(x.id, t) for x, t, _ in r.messages(connections=[c[2], c[0], c[2]])])
    assert out[1] == out[0] and len(out[0]) > 1000


@pytest.mark.parametrize("fixture", ["bag", "overlap_bag"])
def test_window_is_the_filtered_full_read_and_reads_only_its_chunks(request, fixture, monkeypatch):
    path = request.getfixturevalue(fixture)
    spans = _chunk_spans(path)
    read = []
    orig = CompactReader1._read_chunk_index

    def counting(self, cno, *args):
        read.append(cno)
        return orig(self, cno, *args)

    monkeypatch.setattr(CompactReader1, "_read_chunk_index", counting)
    _, full, *_ = _read(CompactReader1, path)
    assert sorted(read) == list(range(len(spans)))  # each chunk read once
    lo, hi = spans[len(spans) // 3][0], spans[len(spans) // 2][0]  # bounds on chunk starts
    for start, stop in ((lo, hi), (lo + 1, hi - 1), (lo, lo + 1)):
        read.clear()
        _, got, *_ = _read(CompactReader1, path, start=start, stop=stop)
        assert got == [m for m in full if start <= m[1] < stop]
        meets = [k for k, (s, e) in enumerate(spans) if e > start and s < stop]
        assert sorted(read) == meets and len(meets) < len(spans) // 2


def test_chunk_summary_keeps_rosbags_topic_counts_and_times(bag):
    """The per-chunk records are folded into one summary after open: the topic counts and
    the first/last times rosbags derives from them are unchanged."""
    got, want = {}, {}
    for cls, out in ((Reader, want), (CompactReader1, got)):
        with cls(bag) as r:
            out["topics"] = {t: i.msgcount for t, i in r.topics.items()}
            out["conns"] = [(c.id, c.topic, c.msgcount) for c in r.connections]
            out["times"] = (r.start_time, r.end_time, r.duration, r.message_count)
            out["chunks"] = len(r.chunk_infos)
    assert want["chunks"] > 20 and got["chunks"] == 1
    assert got["topics"] == want["topics"] and got["times"] == want["times"]
    assert got["conns"] == want["conns"]


def test_open_reads_no_chunk_and_no_index_record(bag, monkeypatch):
    """At open only the index section (connections, chunk infos) is read."""
    from rosbags.rosbag1 import reader as r1

    def fail(*_):
        raise AssertionError("read at open")

    monkeypatch.setattr(CompactReader1, "_read_chunk_index", fail)
    monkeypatch.setattr(r1.Reader, "read_chunk", fail)
    with CompactReader1(bag) as r:
        assert r.message_count == 3000 and len(r._cpos) > 20


def test_release_index_keeps_the_other_topics_and_refuses_the_released(bag):
    with open_recording(bag) as rec:
        before = [(t, n) for t, n, _ in rec.messages(["/b"])]
        counts = dict(rec.topics)
        rec.release_index({"/b"})
        reader = rec._reader.readers[0]
        kept = {c.id for c in reader.connections if c.topic == "/b"}
        assert reader._released == {c.id for c in reader.connections} - kept
        assert [(t, n) for t, n, _ in rec.messages(["/b"])] == before
        assert rec.topics == counts
        with pytest.raises(RecordingError, match="released"):
            next(rec.messages(["/a"]))
        # The reader itself yields nothing of a released connection.
        assert {c.topic for c, _, _ in reader.messages()} == {"/b"}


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


_TRUTH_FIELDS = ("camera_pose", "imu_pose", "gait_phase", "ground_plane", "ground_visible")


def test_read_truth_window_is_the_whole_read_restricted_to_it(sim_walk_level):
    """A window [start, stop) of log time gives the whole read's samples logged in it."""
    from vdga.io._topics import TRUTH_TOPICS

    path, _ = sim_walk_level
    with open_recording(path) as rec:
        full = rec.read_truth()
        # Log time of every truth message, in the order read_truth stores them.
        log = {k: np.array([n for _, n, _ in rec.messages([t])]) for k, t in TRUTH_TOPICS.items()}
        start, stop = rec.start_ns + 1_300_000_000, rec.start_ns + 3_100_000_000
        part = rec.read_truth(start_ns=start, stop_ns=stop)
        empty = rec.read_truth(start_ns=rec.end_ns + 1)
    for name in _TRUTH_FIELDS:
        inside = (log[name] >= start) & (log[name] < stop)
        assert 0 < inside.sum() < inside.size, name
        a, b = getattr(part, name), getattr(full, name)
        np.testing.assert_array_equal(a[0], b[0][inside])
        np.testing.assert_array_equal(a[1], b[1][inside])
        assert a[1].dtype == b[1].dtype
        assert getattr(empty, name)[0].size == 0
    inside = (log["heel_strike"] >= start) & (log["heel_strike"] < stop)
    assert inside.any()
    np.testing.assert_array_equal(part.heel_strike_ns, full.heel_strike_ns[inside])


@pytest.mark.parametrize("name", ["w.bag", "w.mcap", "w_ros2"])
def test_messages_window_in_every_format(tmp_path, name):
    """Recording.messages(start_ns=, stop_ns=) is the filtered full read, in each format."""
    path = tmp_path / name
    t0 = 1_700_000_000_000_000_000
    with RecordingWriter(path) as w:
        for i in range(300):
            t = t0 + i * 5_000_000
            w.write_imu(t, [0, 0, 0, 1], [0, 0, i], [0, 0, 9.81])
            w.write_heel_pressure(t + 2_000_000, float(i % 7))
    with open_recording(path) as rec:
        topics = ["/imu", "/heel_pressure"]
        full = [(t, n) for t, n, _ in rec.messages(topics)]
        start, stop = t0 + 400_000_000, t0 + 1_002_000_000  # stop on an FSR sample: excluded
        got = [(t, n) for t, n, _ in rec.messages(topics, start_ns=start, stop_ns=stop)]
        assert got == [(t, n) for t, n in full if start <= n < stop]
        assert 200 < len(got) < len(full)
        assert (("/heel_pressure", stop) in full) and ("/imu", start) in got
        assert [n for _, n, _ in rec.messages(topics, stop_ns=start)] == [
            n for _, n in full if n < start
        ]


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


def _all_read(path):
    with open_recording(path) as rec:
        reader = type(rec._reader.readers[0])
        topics = {t: c for t, (_, c) in rec.topics.items()}
        msgs = [(t, ns, m.data) for t, ns, m in rec.messages(["/a", "/b", "/c", "/empty"])]
        window = (rec.start_ns, rec.end_ns, rec.message_count)
    return reader, topics, msgs, window


def test_the_installed_rosbags_is_the_tested_series():
    """pyproject pins rosbags to the series the compact index copies; a mismatch here means
    the pin and TESTED_ROSBAGS disagree (and every ROS1 read silently takes the fallback)."""
    from vdga.io import _rosbag1

    assert _rosbag1._rosbags_version() == _rosbag1.TESTED_ROSBAGS
    assert _rosbag1.compact_index_supported()


@pytest.mark.parametrize("seed", range(8))
@pytest.mark.parametrize("batch", [1, 5, 40, 10**6])
def test_chunkwise_merge_is_the_sort_of_all_entries_and_yields_early(seed, batch):
    """Reading chunks in start-time order and yielding what no later chunk can precede gives
    the lexicographic sort of all entries (time, rank, chunk, seq), ties included, whatever
    the read-ahead; with a batch of 1 a chunk is read only once everything before its start
    has been yielded (entries are not held longer than the merge needs)."""
    from vdga.io._rosbag1 import _merged_chunks

    rng = np.random.default_rng(seed)
    chunks = []
    for c in range(int(rng.integers(1, 40))):
        n = int(rng.integers(0 if seed % 2 else 1, 30))
        start = int(rng.integers(0, 60))
        t = start + rng.integers(0, int(rng.integers(1, 30)), n)  # overlapping spans
        rows = np.empty((n, 5), np.int64)
        rows[:, 0], rows[:, 1], rows[:, 2] = t, rng.integers(0, 4, n), c
        rows[:, 3], rows[:, 4] = np.arange(n), rng.integers(0, 10**6, n)
        chunks.append((start, rows))
    order = sorted(range(len(chunks)), key=lambda c: chunks[c][0])
    starts = [chunks[c][0] for c in order]
    yielded: list[np.ndarray] = []

    def load(k):
        if batch == 1 and k and seed % 2 == 0:  # no empty chunk: strictly one at a time
            # Before a chunk is read, what was read and is earlier than its start has been
            # yielded, and nothing else.
            read = np.concatenate([chunks[c][1] for c in order[:k]])
            assert sum(len(b) for b in yielded) == np.sum(read[:, 0] < starts[k])
        rows = chunks[order[k]][1]
        return rows, len(rows)

    for block in _merged_chunks(starts, load, np.concatenate, batch):
        yielded.append(block)
    got = np.concatenate(yielded) if yielded else np.empty((0, 5), np.int64)
    rows = np.concatenate([r for _, r in chunks])
    want = rows[np.lexsort((rows[:, 3], rows[:, 2], rows[:, 1], rows[:, 0]))]
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("damage", ["start_late", "end_early"])
def test_chunk_info_times_disagreeing_with_the_index_give_one_recording_error(
    bag, tmp_path, damage
):
    """The merge and the windows trust the chunk infos' times; a chunk info whose times
    do not cover its messages (a damaged index) is refused, not read out of order."""
    data = bytearray(bag.read_bytes())
    # The times of a chunk info (the fields occur only in the index section) whose chunk
    # holds messages of several times.
    start = end = 0
    while data[start : start + 8] == data[end : end + 8]:
        start = data.index(b"start_time=", start) + len(b"start_time=")
        end = data.index(b"end_time=", start) + len(b"end_time=")
    if damage == "start_late":
        data[start : start + 8] = data[end : end + 8]  # start = end: after its first messages
    else:
        data[end : end + 8] = data[start : start + 8]  # end = start: before its last messages
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(data))
    with (
        open_recording(bad) as rec,
        pytest.raises(RecordingError, match=r"damaged.*outside its chunk's times"),
    ):
        list(rec.messages(["/a", "/b", "/c"]))


def test_an_implausible_chunk_count_gives_one_recording_error(bag, tmp_path):
    """The bag header's chunk count sizes the per-chunk arrays; garbage there is refused
    before anything is allocated (rosbags would read chunk infos up to the end of file)."""
    data = bytearray(bag.read_bytes())
    at = data.index(b"chunk_count=") + len(b"chunk_count=")
    data[at : at + 4] = (2**32 - 1).to_bytes(4, "little")
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(data))
    with pytest.raises(RecordingError, match=r"index is missing/damaged.*chunks do not fit"):
        open_recording(bad)


def test_interleaved_reads_of_one_recording_each_get_their_messages(overlap_bag):
    """A window read while a whole read is under way (``vdga process`` reads the truth of a
    segment while it streams): the two share the file and the decompressed chunk, and each
    gets what it gets alone."""
    with CompactReader1(overlap_bag) as r:
        c = r.connections
        alone_a = [(x.id, t) for x, t, _ in r.messages(connections=[c[0], c[2]])]
        mid = (r.start_time + r.end_time) // 2
        alone_b = [(x.id, t) for x, t, _ in r.messages(connections=[c[3]], start=mid)]
        a, b = r.messages(connections=[c[0], c[2]]), r.messages(connections=[c[3]], start=mid)
        got_a, got_b = [], []
        for i, (x, t, _) in enumerate(a):
            got_a.append((x.id, t))
            if i % 50 == 0:
                got_b.extend((y.id, s) for y, s, _ in (next(b, (None, None, None)),) if y)
        got_b.extend((y.id, s) for y, s, _ in b)
    assert got_a == alone_a and got_b == alone_b and len(alone_b) > 100
