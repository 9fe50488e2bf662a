"""rosbags' ROS1 reader with a compact message index (numpy columns, 16 bytes a message).

rosbags keeps one ``IndexData`` named tuple per message (~180 bytes with its integers): on a
10-minute recording of this device (400,000 messages with the simulator's truth) that is
~70 MB held for the whole read, growing with the recording's length. This subclass parses
the same index records into arrays (stamp, chunk number, offset) and merges the requested
connections by a stable sort on the stamps, which yields the messages in exactly the order
of rosbags' ``heapq.merge`` over its per-connection sorted lists (ties: connection order,
then file order). Everything else (header parsing, chunks, errors) is rosbags' own code.

It copies internals of rosbags' reader (instance attributes such as
``index_data_header_offsets``, ``current_chunk`` and ``chunks``, the field order of its
``Connection`` tuple), so it is used only with the rosbags series it was checked against
(:data:`TESTED_ROSBAGS`); with any other version :func:`compact_index_supported` says no and
recordings are read by rosbags' own reader (same messages, a larger index).
"""

from __future__ import annotations

import functools
import os
from array import array
from collections.abc import Collection, Generator
from io import BytesIO
from typing import Any

import numpy as np
from rosbags.rosbag1 import reader as _r1

__all__ = ["CompactReader1", "compact_index_supported"]

#: Messages whose index entries are turned into Python objects at a time while streaming.
_ENTRY_BLOCK = 4096
_IDX_DTYPE = np.dtype([("sec", "<u4"), ("nsec", "<u4"), ("offset", "<u4")])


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
             "read_uint32", "deserialize_uint32")  # fmt: skip
    return (
        all(hasattr(_r1, n) for n in names)
        and all(
            hasattr(_r1.Reader, n) for n in ("read_index_data", "read_chunk", "messages", "open")
        )
        and getattr(_r1.Connection, "_fields", ())[5:6] == ("msgcount",)
    )


def _merged(
    cols: list[tuple[np.ndarray, np.ndarray, np.ndarray]], block: int = _ENTRY_BLOCK
) -> Generator[tuple[np.ndarray, np.ndarray, np.ndarray], None, None]:
    """Blocks of the time-sorted per-connection columns ``(t, chunk, offset)`` merged in
    ``heapq.merge`` order: by time, ties in connection order, then list order.

    Each block takes from every connection the entries before a bound (the earliest of the
    connections' ``block``-th next stamps), so equal stamps never straddle two blocks, and a
    stable sort of the block's concatenation (in connection order) is the merge's order.
    Memory: a block, not a copy of the whole merged index.
    """
    pos = [0] * len(cols)
    ends = [c[0].size for c in cols]
    while True:
        nxt = [c[0][p + block] for c, p, e in zip(cols, pos, ends, strict=True) if p + block < e]
        if not nxt:
            stop = ends
        else:
            bound = min(nxt)
            stop = [int(np.searchsorted(c[0][p:e], bound, side="left")) + p
                    for c, p, e in zip(cols, pos, ends, strict=True)]  # fmt: skip
            if stop == pos:  # all next entries share the bound's stamp: take its ties
                stop = [int(np.searchsorted(c[0][p:e], bound, side="right")) + p
                        for c, p, e in zip(cols, pos, ends, strict=True)]  # fmt: skip
        parts = [(c, p, q) for c, p, q in zip(cols, pos, stop, strict=True) if q > p]
        if not parts:
            return
        t = np.concatenate([c[0][p:q] for c, p, q in parts])
        order = np.argsort(t, kind="stable")
        yield (
            t[order],
            np.concatenate([c[1][p:q] for c, p, q in parts])[order],
            np.concatenate([c[2][p:q] for c, p, q in parts])[order],
        )
        pos = stop


class CompactReader1(_r1.Reader):
    """``rosbags.rosbag1.Reader`` whose per-message index is three numpy columns."""

    def __init__(self, path: Any) -> None:
        super().__init__(path)
        self._chunk_no: dict[int, int] = {}
        self._parts: dict[int, tuple[bytearray, array]] = {}
        self._idx: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}

    def open(self) -> None:
        """rosbags' open, with the index data collected into arrays."""
        self._parts, self._chunk_no = {}, {}
        super().open()  # calls read_index_data per index record; its lists stay empty
        idx: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        for conn in self.connections:
            parts = self._parts.get(conn.id)
            if parts is not None:
                data, chunks = parts
                rec = np.frombuffer(data, dtype=_IDX_DTYPE)
                pairs = np.frombuffer(chunks, dtype=np.int64).reshape(-1, 2)
                chunk = np.repeat(pairs[:, 0].astype(np.int32), pairs[:, 1])
                t = rec["sec"].astype(np.int64) * 1_000_000_000 + rec["nsec"]
                # rosbags sorts each connection's list by time only (a stable sort).
                order = np.argsort(t, kind="stable")
                idx[conn.id] = (t[order], chunk[order], rec["offset"][order])
            else:
                e = np.zeros(0, np.int64)
                idx[conn.id] = (e, np.zeros(0, np.int32), np.zeros(0, np.uint32))
        self._parts = {}
        self._idx = idx
        self.indexes = {}
        if self.chunk_infos:
            # One summary instead of rosbags' record per chunk (a dict of counts each, ~400
            # bytes, ~1.5 MB per 10 minutes of this device): after open only the first and
            # last time and the per-connection counts are read from them.
            counts: dict[int, int] = {}
            for info in self.chunk_infos:
                for cid, k in info.connection_counts.items():
                    counts[cid] = counts.get(cid, 0) + k
            self.chunk_infos = [
                _r1.ChunkInfo(
                    self.chunk_infos[0].pos,
                    min(x.start_time for x in self.chunk_infos),
                    max(x.end_time for x in self.chunk_infos),
                    counts,
                )
            ]
        self.connections = [
            _r1.Connection(*x[0:5], int(idx[x.id][0].size), *x[6:]) for x in self.connections
        ]

    def close(self) -> None:
        self._idx = {}
        super().close()

    def release(self, keep: Collection[int]) -> None:
        """Free the index of every connection whose id is not in ``keep`` (their messages
        cannot be read any more; counts and times stay)."""
        empty = (np.zeros(0, np.int64), np.zeros(0, np.int32), np.zeros(0, np.uint32))
        for cid in self._idx:
            if cid not in keep:
                self._idx[cid] = empty

    def read_index_data(self, pos: int, indexes: Any) -> None:
        """Parse one index-data record (rosbags' checks) into an array, not into ``indexes``."""
        assert self.bio
        buf = self.bio.read(55)
        if not self.index_data_header_offsets:
            # rosbags' walk over the record header's fields (their order is not fixed).
            (size,) = _r1.deserialize_uint32(buf, 0)
            assert size == 47
            i, connpos, countpos = 4, -1, -1
            while i < size:
                char = buf[i + 6]
                if char == 61:  # ord(b'=')
                    assert buf[i + 7] == 4
                    i += 8
                elif char == 114:  # ord(b'r')
                    if (ver := buf[i + 8]) != 1:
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
        (conn,) = _r1.deserialize_uint32(buf, connpos)
        (count,) = _r1.deserialize_uint32(buf, countpos)
        (size,) = _r1.deserialize_uint32(buf, 51)
        assert size == count * 12
        data = self.bio.read(size)
        assert len(data) == size
        chunk = self._chunk_no.setdefault(pos, len(self._chunk_no))
        # Appended as bytes (one growing buffer per connection, not an object per record:
        # those fragmented the heap for the whole run).
        if conn not in self._parts:
            self._parts[conn] = (bytearray(), array("q"))
        buf_data, buf_chunks = self._parts[conn]
        buf_data += data
        buf_chunks.extend((chunk, count))

    def messages(
        self,
        connections: Collection[Any] = (),
        start: int | None = None,
        stop: int | None = None,
    ) -> Generator[tuple[Any, int, bytes], None, None]:
        """rosbags' ``messages``, merging the compact per-connection indexes."""
        self._check_open()
        assert self.bio
        if not connections:
            connections = self.connections
        connmap = {x.id: x for x in self.connections}
        cols = [self._idx[x.id] for x in connections]
        if not cols:
            return
        chunk_pos = self._chunk_no_to_pos()
        for t, ch, off in _merged(cols):
            for time, cno, offset in zip(t.tolist(), ch.tolist(), off.tolist(), strict=True):
                if start is not None and time < start:
                    continue
                if stop is not None and time >= stop:
                    return
                pos = chunk_pos[cno]
                if self.current_chunk[0] != pos:
                    self.current_chunk[1].close()
                    chunk_header = self.chunks[pos]
                    _ = self.bio.seek(chunk_header.datapos)
                    rawbytes = chunk_header.decompressor(
                        _r1.read_bytes(self.bio, chunk_header.datasize)
                    )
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

    def _chunk_no_to_pos(self) -> list[int]:
        pos = [0] * len(self._chunk_no)
        for p, k in self._chunk_no.items():
            pos[k] = p
        return pos
