"""Benchmark of vdga.io: depth decode rate and peak memory when reading a long recording.

Writes a recording of the device's size (224x171 depth at 45 fps as 16UC1, IMU at 100 Hz,
heel pressure at 100 Hz) into a temporary folder, then reads it in a fresh child process
(so the writer's memory is not counted) and prints:

- decode rate of ``rec.stream({DEPTH})`` in frames/s (one Python thread), against the
  baseline of rosbags' raw message iteration of the same topic in the same run;
- peak RSS of the reading process (``resource.getrusage``), its RSS after the imports, and
  the RSS after 10 % and 100 % of the frames (constant memory = no growth);
- the time of ``read_imu()`` over all IMU samples.

Targets (issue 2): >= 2000 depth frames/s, peak memory < 300 MB for 10 minutes.

    .venv/bin/python tools/bench_io.py                 # 10 minutes (27,000 frames), ROS1 bag, ~30 s
    .venv/bin/python tools/bench_io.py --minutes 10 --format all
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

W, H, FPS, IMU_HZ = 224, 171, 45.0, 100.0
T0_NS = 1_700_000_000_000_000_000


def _rss_mb() -> float:
    with open("/proc/self/statm") as f:
        pages = int(f.read().split()[1])
    return pages * resource.getpagesize() / 2**20


def write(path: Path, minutes: float, storage: str = "mcap") -> dict:
    """Write the benchmark recording; returns counts and the write time."""
    from vdga.geometry import PinholeCamera
    from vdga.io import RecordingWriter

    rng = np.random.default_rng(0)
    cam = PinholeCamera.from_fov(W, H, 62.0, 45.0)
    # A tilted floor with ~5 % invalid pixels, a few variants cycled (the content does not
    # change the decode cost, only its size does).
    v = np.arange(H, dtype=np.float32)[:, None]
    frames = []
    for k in range(4):
        d = np.broadcast_to(0.4 + 0.01 * v + 0.05 * k, (H, W)).astype(np.float32).copy()
        d[rng.random((H, W)) < 0.05] = np.nan
        frames.append(d)
    n_depth = round(minutes * 60 * FPS)
    n_imu = round(minutes * 60 * IMU_HZ)
    t_depth = T0_NS + np.rint(np.arange(n_depth) * 1e9 / FPS).astype(np.int64)
    t_imu = T0_NS + np.rint(np.arange(n_imu) * 1e9 / IMU_HZ).astype(np.int64)
    t = time.perf_counter()
    with RecordingWriter(path, storage=storage) as w:
        w.write_camera_info(T0_NS, cam)
        i = j = 0
        # Merge the two clocks so that writes are in non-decreasing time order.
        while i < n_depth or j < n_imu:
            if j >= n_imu or (i < n_depth and t_depth[i] <= t_imu[j]):
                w.write_depth(int(t_depth[i]), frames[i % 4])
                i += 1
            else:
                ts = int(t_imu[j])
                w.write_imu(ts, [0.0, 0.0, 0.0, 1.0], [0.1, 0.2, 0.3], [0.0, 0.0, 9.81])
                w.write_heel_pressure(ts, 1.0 + 0.5 * np.sin(j / 50.0))
                j += 1
    size = sum(p.stat().st_size for p in ([path] if path.is_file() else path.rglob("*")))
    return {
        "depth_frames": n_depth,
        "imu_samples": n_imu,
        "write_s": time.perf_counter() - t,
        "bytes": size,
    }


def read(path: Path) -> dict:
    """Read the recording (run in a child process); returns rates and memory."""
    import vdga.io
    from vdga.records import StreamKind

    rss_import = _rss_mb()
    out: dict = {"rss_after_import_mb": rss_import}
    with vdga.io.open_recording(path) as rec:
        n = rec.topics["/depth"][1]
        # Baseline: rosbags' raw iteration of the same messages (no deserialisation).
        reader = rec._reader
        conns = [c for c in reader.connections if c.topic == "/depth"]
        t = time.perf_counter()
        nbytes = 0
        for _, _, raw in reader.messages(connections=conns):
            nbytes += len(raw)
        out["raw_fps"] = n / (time.perf_counter() - t)

        marks = {}
        count = 0
        nan_px = 0
        t = time.perf_counter()
        for f in rec.stream({StreamKind.DEPTH}):
            count += 1
            if count == max(1, n // 10):
                marks["rss_at_10pct_mb"] = _rss_mb()
            nan_px += 0 if count % 100 else int(np.isnan(f.depth_m).sum())
        out["decode_fps"] = count / (time.perf_counter() - t)
        marks["rss_at_100pct_mb"] = _rss_mb()
        out.update(marks)

        t = time.perf_counter()
        imu = rec.read_imu()
        out["read_imu_s"] = time.perf_counter() - t
        out["imu_samples"] = len(imu)
        t = time.perf_counter()
        k = sum(1 for _ in rec.stream())
        out["stream_all_msgs_per_s"] = k / (time.perf_counter() - t)
    out["decoded_frames"] = count
    out["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument(
        "--minutes",
        type=float,
        default=10.0,
        help="recording length (default 10, the issue target)",
    )
    ap.add_argument(
        "--format", choices=["bag", "mcap", "ros2-sqlite3", "ros2-mcap", "all"], default="bag"
    )
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    ap.add_argument("--_read", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args._read:
        print(json.dumps(read(Path(args._read))))
        return
    formats = (
        ["bag", "mcap", "ros2-sqlite3", "ros2-mcap"] if args.format == "all" else [args.format]
    )
    results = {}
    with tempfile.TemporaryDirectory(prefix="vdga-bench-io-") as tmp:
        for fmt in formats:
            name = {
                "bag": "rec.bag",
                "mcap": "rec.mcap",
                "ros2-sqlite3": "rec_sqlite3",
                "ros2-mcap": "rec_mcap",
            }[fmt]
            path = Path(tmp) / name
            w = write(path, args.minutes, storage="sqlite3" if fmt == "ros2-sqlite3" else "mcap")
            proc = subprocess.run(
                [sys.executable, __file__, "--_read", str(path)],
                capture_output=True,
                text=True,
                check=False,
            )
            if proc.returncode:
                sys.exit(f"reader failed for {fmt}:\n{proc.stderr}")
            r = json.loads(proc.stdout.strip().splitlines()[-1])
            results[fmt] = {**w, **r}
            if path.is_dir():
                import shutil

                shutil.rmtree(path)
            else:
                path.unlink()
    if args.json:
        print(json.dumps({"minutes": args.minutes, "results": results}, indent=2))
        return
    print(
        f"vdga.io benchmark: {args.minutes:g} min at {FPS:g} fps, {W}x{H} 16UC1 depth + {IMU_HZ:g} Hz IMU/FSR"
    )
    for fmt, r in results.items():
        print(
            f"\n[{fmt}] {r['depth_frames']} depth frames, {r['imu_samples']} IMU samples, "
            f"{r['bytes'] / 2**20:.0f} MB, written in {r['write_s']:.1f} s"
        )
        print(
            f"  decode  {r['decode_fps']:8.0f} frames/s   (target >= 2000: "
            f"{'ok' if r['decode_fps'] >= 2000 else 'MISSED'}; ratio to raw rosbags iteration "
            f"{r['raw_fps']:.0f}/s: {r['decode_fps'] / r['raw_fps']:.2f})"
        )
        print(
            f"  memory  peak RSS {r['peak_rss_mb']:.0f} MB (target < 300: "
            f"{'ok' if r['peak_rss_mb'] < 300 else 'MISSED'}); after imports "
            f"{r['rss_after_import_mb']:.0f} MB, at 10 % {r['rss_at_10pct_mb']:.0f} MB, "
            f"at 100 % {r['rss_at_100pct_mb']:.0f} MB"
        )
        print(
            f"  read_imu {r['read_imu_s']:.2f} s for {r['imu_samples']} samples; "
            f"stream(all) {r['stream_all_msgs_per_s']:.0f} msgs/s"
        )


if __name__ == "__main__":
    main()
