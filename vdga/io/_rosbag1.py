"""rosbags' ROS1 reader with a lazy, per-chunk message index.

rosbags reads every ``IndexData`` record of a bag at ``open`` and keeps one named tuple per
message (~180 bytes with its integers): on a 10-minute recording of this device (400,000
messages with the simulator's truth) that is ~70 MB held for the whole read, growing with the
recording's length. This subclass keeps at open only what is per chunk (its position,
first/last time, the number of index records and of messages after it, which connections it
holds: ~40 bytes a chunk, 0.9 MB for 60 minutes of the simulator's bag against ~40 MB for
the index of the previous reader) and reads a chunk's index records when the time-ordered
merge reaches the chunk's start time, for the requested connections only; the entries are
dropped once their messages are yielded. Memory while streaming: the entries of the chunks
that overlap in time, a read-ahead batch of :data:`_BATCH` entries, and one decompressed
chunk.

The messages come in exactly rosbags' order: rosbags sorts each connection's entries by time
(stable over file order: chunk-info order, then the order inside the chunk's records) and
``heapq.merge``-s the connections in the order they were asked for (ties: the earlier
connection first). Here an entry of time ``t`` is yielded only once every chunk whose start
time is <= ``t`` has been read (ties with the next chunk's start wait for it), and the
entries read so far are sorted by (time, connection rank, chunk, position in the chunk).
Windowed reads (``start``/``stop``) read only the chunks whose time span meets the window.

It copies internals of rosbags' reader (the start of ``open``, the index-record layout
parsed in ``read_index_data``, instance attributes such as ``current_chunk`` and
``chunk_infos``, the field order of its ``Connection`` tuple), so it is used only with the
rosbags series it was checked against (:data:`TESTED_ROSBAGS`); with any other version
:func:`compact_index_supported` says no and recordings are read by rosbags' own reader (same
messages, its full index).
"""

from __future__ import annotations

import functools
import os
import re
from collections.abc import Callable, Collection, Generator, Sequence
from contextlib import suppress
from io import BytesIO
from typing import Any

import numpy as np
from rosbags.rosbag1 import reader as _r1

__all__ = ["CompactReader1", "compact_index_supported"]

_IDX_DTYPE = np.dtype([("sec", "<u4"), ("nsec", "<u4"), ("offset", "<u4")])
#: Columns of an index block: log time ns, rank of the connection in the request, chunk
#: number (chunk-info order), position among the chunk's entries of that connection, offset
#: of the message record in the decompressed chunk.
T, RANK, CHUNK, SEQ, OFFSET = range(5)
#: Index entries read ahead (over chunks) per block of the merge: big enough that numpy's
#: per-call costs are paid per block, not per chunk (~100 messages); 40 bytes each.
_BATCH = 4096

#: The rosbags (major, minor) series whose reader internals this module copies.
TESTED_ROSBAGS = (0, 11)


@functools.cache
def _rosbags_version() -> tuple[int, ...]:
    """The installed rosbags' (major, minor), or () when unknown."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        parts = version("rosbags").split(".")[:2]
        return tuple(int(p) for p in parts)
    except (PackageNotFoundError, ValueError):
        return ()


def compact_index_supported() -> bool:
    """Whether the installed rosbags is the tested series and has the reader internals this
    subclass relies on (the names are checked too, against a reinstall in place)."""
    if _rosbags_version() != TESTED_ROSBAGS:
        return False
    names = ("Header", "RecordType", "ReaderError", "Connection", "ChunkInfo", "read_bytes",
             "read_uint32", "deserialize_uint32", "decompressors")  # fmt: skip
    return (
        all(hasattr(_r1, n) for n in names)
        and all(
            hasattr(_r1.Reader, n)
            for n in ("read_connection", "read_chunk_info", "messages", "open", "close")
        )
        and getattr(_r1.Connection, "_fields", ())[5:6] == ("msgcount",)
    )


def _merged_chunks(
    starts: Sequence[int],
    load: Callable[[int], tuple[Any, int]],
    to_rows: Callable[[list[Any]], np.ndarray],
    batch: int = _BATCH,
) -> Generator[np.ndarray, None, None]:
    """Blocks of index entries in merge order, reading the chunks in order of start time.

    Parameters
    ----------
    starts : sequence of int
        Start time (ns) of each chunk to read, in reading order (non-decreasing).
    load : callable
        ``load(k)``: ``(raw, n)``, the ``k``-th chunk's entries in any form and their number.
    to_rows : callable
        ``to_rows([raw, ...])``: the entries of those chunks as (N, 5) int64 rows with the
        columns :data:`T`, :data:`RANK`, :data:`CHUNK`, :data:`SEQ`, :data:`OFFSET` (one
        conversion for many small chunks: numpy's per-call cost is paid per batch); every
        time of chunk ``k`` >= ``starts[k]``.
    batch : int
        Chunks are read ahead (at least one per step) until ``batch`` entries have been read
        since the last block was yielded.

    Yields
    ------
    ndarray
        (M, 5) int64 rows sorted by (time, rank, chunk, seq): concatenated, the lexicographic
        sort of all the chunks' entries. A block holds every entry read so far that is
        earlier than the next unread chunk's start (no later chunk can precede it; ties
        wait for that chunk); the others wait in memory until a later block.
    """
    pool = np.empty((0, 5), np.int64)
    n, k = len(starts), 0
    while k < n or len(pool):
        raws, waiting = [], 0
        while k < n and (not raws or waiting < batch):
            raw, m = load(k)
            raws.append(raw)
            waiting += m
            k += 1
        if raws:
            new = to_rows(raws)
            pool = np.concatenate([pool, new]) if len(pool) else new
        if k < n:
            ready = pool[:, T] < starts[k]
            out, pool = pool[ready], pool[~ready]
        else:
            out, pool = pool, pool[:0]
        if len(out):
            yield out[np.lexsort((out[:, SEQ], out[:, CHUNK], out[:, RANK], out[:, T]))]


class CompactReader1(_r1.Reader):
    """``rosbags.rosbag1.Reader`` that reads a chunk's message index when it is needed."""

    def __init__(self, path: Any) -> None:
        super().__init__(path)
        self._clear_tables()

    def _clear_tables(self) -> None:
        # Per chunk (chunk-info order): file position, first log time, one past the last,
        # number of index records after the chunk data and of messages (the records' size),
        # and which connections it holds (bits, column = position of the connection in
        # ``self.connections``).
        self._cpos = np.zeros(0, np.int64)
        self._cstart = np.zeros(0, np.int64)
        self._cend = np.zeros(0, np.int64)
        self._cnrec = np.zeros(0, np.int32)
        self._cnmsg = np.zeros(0, np.int64)
        self._cbits = np.zeros((0, 0), np.uint8)
        self._ccol: dict[int, int] = {}
        self._released: set[int] = set()

    def open(self) -> None:
        """rosbags' open up to the chunk infos; chunks and index records are read later."""
        if self.bio is not None:
            raise _r1.ReaderError("Reader is already open.")
        try:
            self.bio = self.path.open("rb")
        except PermissionError:
            raise
        except OSError as err:
            raise _r1.ReaderError(
                f"Could not open file {str(self.path)!r}: {err.strerror}."
            ) from err
        try:
            self._open_index()
        except BaseException:
            with suppress(Exception):
                self.close()
            raise

    def _open_index(self) -> None:
        """rosbags' checks of the magic and bag header, then the connections and chunk infos
        (the index section at the end of the file) into per-chunk arrays."""
        assert self.bio
        self._clear_tables()
        magic = self.bio.readline().decode()
        if not magic:
            raise _r1.ReaderError(f"File {str(self.path)!r} seems to be empty.")
        matches = re.match(r"#ROSBAG V(\d+).(\d+)\n", magic)
        if not matches:
            raise _r1.ReaderError("File magic is invalid.")
        major, minor = matches.groups()
        if (version := int(major) * 100 + int(minor)) != 200:
            raise _r1.ReaderError(f"Bag version {version!r} is not supported.")
        header = _r1.Header.read(self.bio, _r1.RecordType.BAGHEADER)
        index_pos = header.get_uint64("index_pos")
        conn_count = header.get_uint32("conn_count")
        chunk_count = header.get_uint32("chunk_count")
        try:
            encryptor: str | None = header.get_string("encryptor")
        except _r1.ReaderError:
            encryptor = None
        if encryptor:
            raise _r1.ReaderError(f"Bag encryption {encryptor!r} is not supported.")
        if index_pos == 0:
            raise _r1.ReaderError("Bag is not indexed, reindex before reading.")
        if chunk_count == 0:
            return
        # A chunk info is >= 108 bytes: a garbage count must not size the arrays below.
        if chunk_count * 108 > os.fstat(self.bio.fileno()).st_size - index_pos:
            raise _r1.ReaderError(
                f"Bag index looks damaged: {chunk_count} chunks do not fit in the index section"
            )
        _ = self.bio.seek(index_pos)
        try:
            self.connections = [self.read_connection() for _ in range(conn_count)]
            self._ccol = {c.id: i for i, c in enumerate(self.connections)}
            pos = np.empty(chunk_count, np.int64)
            start = np.empty(chunk_count, np.int64)
            end = np.empty(chunk_count, np.int64)
            nrec = np.empty(chunk_count, np.int32)
            nmsg = np.empty(chunk_count, np.int64)
            has = np.zeros((chunk_count, len(self.connections)), bool)
            counts: dict[int, int] = {}
            for k in range(chunk_count):
                # One chunk info at a time (rosbags' record holds a dict, ~400 bytes).
                info = self.read_chunk_info()
                pos[k], start[k], end[k] = info.pos, info.start_time, info.end_time
                nrec[k] = len(info.connection_counts)
                nmsg[k] = sum(info.connection_counts.values())
                for cid, n in info.connection_counts.items():
                    counts[cid] = counts.get(cid, 0) + n
                    if n and (col := self._ccol.get(cid)) is not None:
                        has[k, col] = True
        except _r1.ReaderError as err:
            raise _r1.ReaderError(f"Bag index looks damaged: {err.args}") from None
        self._cpos, self._cstart, self._cend, self._cnrec = pos, start, end, nrec
        self._cnmsg = nmsg
        self._cbits = np.packbits(has, axis=1)
        # One summary in place of rosbags' record per chunk: rosbags' start_time, end_time
        # and topics read only the first/last time and the per-connection counts from them.
        self.chunk_infos = [_r1.ChunkInfo(int(pos[0]), int(start.min()), int(end.max()), counts)]
        self.connections = [
            _r1.Connection(*x[0:5], counts.get(x.id, 0), *x[6:]) for x in self.connections
        ]

    def close(self) -> None:
        self._clear_tables()
        super().close()

    def release(self, keep: Collection[int]) -> None:
        """Mark every connection whose id is not in ``keep`` as released: its messages are
        not yielded any more (counts and times stay). The index is read per chunk while
        streaming, so this frees nothing; it keeps the semantics of ``release_index``."""
        self._released |= {c.id for c in self.connections if c.id not in keep}

    def _holds(self, cols: Collection[int]) -> np.ndarray:
        """(n_chunks,) bool: whether each chunk holds a message of one of these columns."""
        out = np.zeros(len(self._cpos), bool)
        for col in cols:
            out |= (self._cbits[:, col >> 3] >> (7 - (col & 7))) & 1 == 1
        return out

    def _read_chunk_index(
        self, cno: int, wanted: Collection[int]
    ) -> tuple[_r1.Chunk, list[int], list[bytes]]:
        """The header of chunk ``cno``, and the connection id and raw entries (12 bytes each)
        of each of its index records whose connection is in ``wanted``."""
        assert self.bio
        bio = self.bio
        _ = bio.seek(int(self._cpos[cno]))
        header = _r1.Header.read(bio, _r1.RecordType.CHUNK)
        compression = header.get_string("compression")
        datasize = _r1.read_uint32(bio)
        datapos = bio.tell()
        try:
            decompressor = _r1.decompressors[compression]
        except KeyError:
            raise _r1.ReaderError(f"Compression {compression!r} is not supported.") from None
        _ = bio.seek(datasize, os.SEEK_CUR)
        # The chunk's index records follow its data: read them in one go, sized from the
        # chunk info's counts (read on where the records say more).
        need = 55 * int(self._cnrec[cno]) + 12 * int(self._cnmsg[cno])
        buf = bio.read(min(need, 1 << 24))  # a cap against garbage counts
        i, conns, parts = 0, [], []
        for _ in range(int(self._cnrec[cno])):
            if len(buf) < i + 55:
                buf += _r1.read_bytes(bio, i + 55 - len(buf))
            conn, size = self._index_header(buf, i)
            i += 55
            if len(buf) < i + size:
                buf += _r1.read_bytes(bio, i + size - len(buf))
            if conn in wanted:
                conns.append(conn)
                parts.append(buf[i : i + size])
            i += size
        return _r1.Chunk(datasize, datapos, decompressor), conns, parts

    def _rows(
        self,
        chunks: list[tuple[int, list[int], list[bytes]]],
        ranks: dict[int, list[int]],
        start: int | None,
        stop: int | None,
    ) -> np.ndarray:
        """Index rows (as in :func:`_merged_chunks`) of ``(chunk number, connection ids, raw
        entries)`` of several chunks, restricted to ``[start, stop)``; one numpy pass."""
        cnos = [c for c, conns, _ in chunks for _ in conns]
        conns = [x for _, cs, _ in chunks for x in cs]
        parts = [x for _, _, ps in chunks for x in ps]
        if not parts:
            return np.empty((0, 5), np.int64)
        rec = np.frombuffer(b"".join(parts), dtype=_IDX_DTYPE)
        part = np.repeat(np.arange(len(parts)), [len(x) // 12 for x in parts])
        cno = np.array(cnos, np.int64)[part]
        t = rec["sec"].astype(np.int64) * 1_000_000_000 + rec["nsec"]
        if ((t < self._cstart[cno]) | (t >= self._cend[cno])).any():
            raise _r1.ReaderError(
                "Bag index looks damaged: a message time lies outside its chunk's times"
            )
        rows = np.empty((t.size, 5), np.int64)
        rows[:, T], rows[:, CHUNK], rows[:, OFFSET] = t, cno, rec["offset"]
        # The entries of one connection in one chunk keep their record order in SEQ
        # (rosbags' stable sort).
        rows[:, SEQ] = np.arange(t.size)
        rows[:, RANK] = np.array([ranks[c][0] for c in conns], np.int64)[part]
        extra = [  # a connection asked for more than once is merged once per rank
            (rows[part == k], r) for k, c in enumerate(conns) for r in ranks[c][1:]
        ]
        if extra:
            for sub, r in extra:
                sub[:, RANK] = r
            rows = np.concatenate([rows, *(sub for sub, _ in extra)])
        if start is not None or stop is not None:
            keep = np.ones(len(rows), bool)
            if start is not None:
                keep &= rows[:, T] >= start
            if stop is not None:
                keep &= rows[:, T] < stop
            rows = rows[keep]
        return rows

    def _index_header(self, buf: bytes, at: int) -> tuple[int, int]:
        """Connection id and data size of the index-data record whose 55-byte header is at
        ``buf[at:]``; rosbags' parse of the header fields and its checks."""
        if not self.index_data_header_offsets:
            # rosbags' walk over the record header's fields (their order is not fixed).
            (size,) = _r1.deserialize_uint32(buf, at)
            assert size == 47
            i, connpos, countpos = 4, -1, -1
            while i < size:
                char = buf[at + i + 6]
                if char == 61:  # ord(b'=')
                    assert buf[at + i + 7] == 4
                    i += 8
                elif char == 114:  # ord(b'r')
                    if (ver := buf[at + i + 8]) != 1:
                        raise _r1.ReaderError(f"IDXDATA version {ver} is not supported.")
                    i += 12
                elif char == 110:  # ord(b'n')
                    connpos = i + 9
                    i += 13
                else:
                    assert char == 117  # ord(b'u')
                    countpos = i + 10
                    i += 14
            self.index_data_header_offsets = (connpos, countpos)
        connpos, countpos = self.index_data_header_offsets
        (conn,) = _r1.deserialize_uint32(buf, at + connpos)
        (count,) = _r1.deserialize_uint32(buf, at + countpos)
        (size,) = _r1.deserialize_uint32(buf, at + 51)
        assert size == count * 12
        return conn, size

    def messages(
        self,
        connections: Collection[Any] = (),
        start: int | None = None,
        stop: int | None = None,
    ) -> Generator[tuple[Any, int, bytes], None, None]:
        """rosbags' ``messages`` (same messages, same order), reading the index per chunk.

        Parameters
        ----------
        connections : collection of Connection
            Connections to read, in merge-tie order; empty: all.
        start, stop : int, optional
            Log-time window ``[start, stop)`` in ns; only the chunks whose time span meets it
            are read.

        Yields
        ------
        tuple
            ``(connection, log time ns, raw message bytes)``. Released connections
            (:meth:`release`) yield nothing.
        """
        self._check_open()
        assert self.bio
        if not connections:
            connections = self.connections
        connmap = {x.id: x for x in self.connections}
        ranks: dict[int, list[int]] = {}
        for rank, conn in enumerate(connections):
            if conn.id not in self._released and conn.id in self._ccol:
                ranks.setdefault(conn.id, []).append(rank)
        if not ranks or not len(self._cpos):
            return
        sel = self._holds([self._ccol[cid] for cid in ranks])
        if start is not None:
            sel &= self._cend > start
        if stop is not None:
            sel &= self._cstart < stop
        cand = np.flatnonzero(sel)
        cand = cand[np.argsort(self._cstart[cand], kind="stable")]
        starts = self._cstart[cand].tolist()
        # Chunk headers of the chunks with entries not yet yielded, and how many.
        headers: dict[int, _r1.Chunk] = {}
        pending: dict[int, int] = {}

        def load(k: int) -> tuple[tuple[int, list[int], list[bytes]], int]:
            cno = int(cand[k])
            header, conns, parts = self._read_chunk_index(cno, ranks)
            headers[cno] = header
            return (cno, conns, parts), sum(len(p) for p in parts) // 12

        def to_rows(chunks: list[tuple[int, list[int], list[bytes]]]) -> np.ndarray:
            rows = self._rows(chunks, ranks, start, stop)
            lo = min(c for c, _, _ in chunks)
            counts = np.bincount(
                rows[:, CHUNK] - lo, minlength=max(c for c, _, _ in chunks) - lo + 1
            )
            for c, _, _ in chunks:
                if n := int(counts[c - lo]):
                    pending[c] = n
                else:  # nothing of it in the window
                    del headers[c]
            return rows

        bio = self.bio
        for block in _merged_chunks(starts, load, to_rows):
            cols = (
                block[:, T].tolist(),
                block[:, CHUNK].tolist(),
                self._cpos[block[:, CHUNK]].tolist(),
                block[:, OFFSET].tolist(),
            )
            for time, cno, pos, offset in zip(*cols, strict=True):
                # Checked at every message, as rosbags does: another read of this reader
                # may have replaced the decompressed chunk between two of ours.
                if self.current_chunk[0] != pos:
                    self.current_chunk[1].close()
                    chunk_header = headers[cno]
                    _ = bio.seek(chunk_header.datapos)
                    rawbytes = chunk_header.decompressor(_r1.read_bytes(bio, chunk_header.datasize))
                    self.current_chunk = (pos, BytesIO(rawbytes))
                chunk = self.current_chunk[1]
                _ = chunk.seek(offset)
                while True:
                    header = _r1.Header.read(chunk)
                    have = header.get_uint8("op")
                    if have != _r1.RecordType.CONNECTION:
                        break
                    _ = chunk.seek(_r1.read_uint32(chunk), os.SEEK_CUR)
                if have != _r1.RecordType.MSGDATA:
                    raise _r1.ReaderError("Expected to find message data.")
                data = _r1.read_bytes(chunk, _r1.read_uint32(chunk))
                connection = connmap[header.get_uint32("conn")]
                assert time == header.get_time("time")
                yield connection, time, data
            # Chunk numbers in a block are few and usually neighbours (a bincount over
            # their range, not a sort).
            lo = int(block[:, CHUNK].min())
            counts = np.bincount(block[:, CHUNK] - lo)
            done = np.flatnonzero(counts)
            for cno, k in zip((done + lo).tolist(), counts[done].tolist(), strict=True):
                pending[cno] -= k
                if not pending[cno]:
                    del pending[cno], headers[cno]
