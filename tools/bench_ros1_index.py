"""Benchmark of the ROS1 reader's index: memory held after open, peak while streaming, times.

For a given ROS1 bag, runs in fresh child processes (one per code tree and measurement):

- ``open``: time of ``open_recording`` and the Python memory it holds once open
  (tracemalloc, current traced bytes after open);
- ``stream``: time of ``Recording.stream([DEPTH, IMU, HEEL_PRESSURE])`` over the whole file
  and the process's RSS after open and its peak (``ru_maxrss``) at the end (no tracemalloc:
  it would slow the loop);
- ``traced``: the same stream under tracemalloc, for the Python heap's peak while streaming
  (slow; with ``--traced``);
- ``window``: time of reading ``--window-min`` minutes of depth+IMU+FSR from the middle of
  the file with ``Recording.messages(start_ns=, stop_ns=)`` (only where the code has it).

With ``--ref DIR`` (another checkout of vdga, e.g. a ``git worktree`` of an older commit)
the same measurements run with ``PYTHONPATH=DIR`` and the ratios this/ref are printed. Each
measurement runs ``--repeat`` times per tree, in alternating order (the first run of a big
bag warms the page cache); the minimum is kept.

    .venv/bin/python tools/bench_ros1_index.py BAG [--ref /tmp/vdga_old] [--traced] [--json]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * resource.getpagesize() / 2**20


def _child(bag: str, what: str, window_min: float) -> dict:
    import tracemalloc

    from vdga.io import open_recording
    from vdga.records import StreamKind

    kinds = [StreamKind.DEPTH, StreamKind.IMU, StreamKind.HEEL_PRESSURE]
    out: dict = {"rss_after_import_mb": _rss_mb()}
    if what in ("open", "traced"):
        tracemalloc.start()
    t0 = time.perf_counter()
    rec = open_recording(bag)
    out["open_s"] = time.perf_counter() - t0
    out["rss_after_open_mb"] = _rss_mb()
    if what in ("open", "traced"):
        out["traced_after_open_mb"] = tracemalloc.get_traced_memory()[0] / 2**20
    with rec:
        if what in ("stream", "traced"):
            if what == "traced":
                tracemalloc.reset_peak()
            t0 = time.perf_counter()
            n = sum(1 for _ in rec.stream(kinds))
            out["stream_s"] = time.perf_counter() - t0
            out["records"] = n
            out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            out["rss_end_mb"] = _rss_mb()
            if what == "traced":
                out["traced_peak_stream_mb"] = tracemalloc.get_traced_memory()[1] / 2**20
        if what == "window":
            topics = [rec.topic_map.topic(k) for k in kinds]
            mid = (rec.start_ns + rec.end_ns) // 2
            start = mid - int(window_min * 30e9)
            stop = mid + int(window_min * 30e9)
            t0 = time.perf_counter()
            try:
                n = sum(1 for _ in rec.messages(topics, start_ns=start, stop_ns=stop))
            except TypeError:  # code without windowed reads
                return out
            out["window_s"] = time.perf_counter() - t0
            out["window_messages"] = n
            t0 = time.perf_counter()
            m = sum(1 for _ in rec.messages(topics))
            out["full_messages_s"] = time.perf_counter() - t0
            out["full_messages"] = m
    return out


def _run(tree: Path, bag: str, what: str, window_min: float) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree))
    cmd = [sys.executable, str(Path(__file__).resolve()), bag, "--child", what]
    cmd += ["--window-min", str(window_min)]
    r = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    if r.returncode:
        raise SystemExit(f"child {what} in {tree} failed:\n{r.stderr}")
    return json.loads(r.stdout)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("bag")
    p.add_argument("--ref", type=Path, help="another vdga checkout to compare with")
    p.add_argument("--traced", action="store_true", help="also stream under tracemalloc")
    p.add_argument("--window-min", type=float, default=2.0)
    p.add_argument("--repeat", type=int, default=2, help="runs of each measurement (min kept)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--child", help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child:
        print(json.dumps(_child(a.bag, a.child, a.window_min)))
        return
    whats = ["open", "stream", "window"] + (["traced"] if a.traced else [])
    trees = {"this": ROOT} | ({"ref": a.ref.resolve()} if a.ref else {})
    res: dict[str, dict] = {name: {} for name in trees}
    names = list(trees)
    for rep in range(a.repeat):
        for what in whats:
            # Interleaved, in alternating order, so page-cache warmth is shared; the minimum
            # of the repeats is kept (times and memory alike).
            for name in names if rep % 2 == 0 else names[::-1]:
                for k, v in _run(trees[name], a.bag, what, a.window_min).items():
                    res[name][k] = min(v, res[name].get(k, v))
    if a.json:
        print(json.dumps(res, indent=1))
        return
    keys = sorted({k for r in res.values() for k in r})
    print(f"{'':26s}" + "".join(f"{n:>12s}" for n in trees) + ("   this/ref" if a.ref else ""))
    for k in keys:
        vals = [res[n].get(k) for n in trees]
        row = f"{k:26s}" + "".join(f"{v:12.3f}" if v is not None else f"{'-':>12s}" for v in vals)
        if a.ref and all(v for v in vals):
            row += f"   {vals[0] / vals[1]:8.3f}"
        print(row)


if __name__ == "__main__":
    main()
