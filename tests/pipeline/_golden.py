"""The golden-output walks: short simulated recordings processed by ``vdga process``.

Shared by tests/pipeline/test_golden.py (compares) and tools/regen_golden.py (writes the
golden files). Each case is a simulated hallway walk (small depth images so that it simulates
in seconds) processed through the command line; what is compared (DESIGN.md "Processing
outputs") is ground.csv without its ``ms`` column (wall time), gait.csv, and summary.json
without ``timing`` and ``ground.ms_per_frame`` (wall time) and with the recording's path made relative.

The golden files hold, per case, the SHA-256 of the two CSVs (as compared) and the compared
summary itself (so that a change shows which numbers moved).
"""

from __future__ import annotations

import csv
import dataclasses
import hashlib
import io
import json
from pathlib import Path

GOLDEN_DIR = Path(__file__).parent / "golden"

#: name -> (simulation settings, extra `vdga process` arguments, config YAML or None).
CASES: dict[str, tuple[dict, list[str], str | None]] = {
    # 24 s hallway walk with its mount: the default run (figures and .rrd on).
    "hallway_mount": ({"duration_s": 24.0, "seed": 5}, [], None),
    # The same kind of walk with the FSR topic remapped to nothing: no heel strikes, no
    # labels, no phase model; no .rrd.
    "no_fsr": (
        {"duration_s": 20.0, "seed": 6},
        ["--topic", "heel_pressure=/no_such_fsr", "--no-rrd"],
        None,
    ),
    # 30 s in three segments of 10 s (margins 4 s): per-segment tilt fits, a model trained
    # on the first segment.
    "segmented": (
        {"duration_s": 30.0, "seed": 7},
        ["--no-rrd"],
        "pipeline:\n  segment_s: 10.0\n  segment_margin_s: 4.0\n  figures: false\n",
    ),
}


def simulate(path: Path, duration_s: float, seed: int):
    """A hallway walk at 56 x 43 depth pixels, 15 Hz (a 30 s walk simulates in seconds)."""
    from vdga.sim import WalkConfig, simulate_walk

    c = WalkConfig(terrain="hallway", duration_s=duration_s, seed=seed)
    depth = dataclasses.replace(
        c.depth, width=56, height=43, fx=51.25, fy=51.25, cx=28.1, cy=21.3, rate_hz=15.0,
        write_intensity=False,
    )  # fmt: skip
    return simulate_walk(path, dataclasses.replace(c, depth=depth))


def run_case(name: str, folder: Path) -> Path:
    """Simulate case ``name`` into ``folder`` and process it with ``vdga process``; returns
    the output folder."""
    from vdga.cli import main

    sim_kw, args, yaml_text = CASES[name]
    folder.mkdir(parents=True, exist_ok=True)
    bag = folder / f"{name}.bag"
    simulate(bag, **sim_kw)
    mount = folder / f"{name}.mount.yaml"
    assert mount.exists()  # the simulator writes the mount beside the recording
    argv = ["process", str(bag), "--out", str(folder / "out"), "--mount", str(mount), *args]
    if yaml_text is not None:
        (folder / "config.yaml").write_text(yaml_text)
        argv += ["--config", str(folder / "config.yaml")]
    try:
        main(argv)
    except SystemExit as exc:
        if exc.code:
            raise RuntimeError(f"vdga {' '.join(argv)} exited {exc.code}") from None
    return folder / "out"


def _csv_without(path: Path, drop: set[str]) -> str:
    rows = list(csv.reader(path.open(newline="")))
    keep = [i for i, h in enumerate(rows[0]) if h not in drop]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    for r in rows:
        w.writerow([r[i] for i in keep])
    return buf.getvalue()


def compared(out: Path) -> dict:
    """What the golden test compares of one output folder."""
    res = {}
    for name, drop in (("ground.csv", {"ms"}), ("gait.csv", set())):
        p = out / name
        res[name] = (
            hashlib.sha256(_csv_without(p, drop).encode()).hexdigest() if p.exists() else None
        )
    summary = json.loads((out / "summary.json").read_text())
    summary.pop("timing", None)
    summary.get("ground", {}).pop("ms_per_frame", None)  # wall time too
    summary["recording"] = Path(summary["recording"]).name
    res["summary.json"] = summary
    return res


def golden_path(name: str) -> Path:
    return GOLDEN_DIR / f"{name}.json"


def mismatches(got, want, path: str = "", rel: float = 1e-9) -> list[str]:
    """Where two compared dicts differ (floats within ``rel`` relative, 1e-12 absolute)."""
    import math

    if isinstance(want, dict) and isinstance(got, dict):
        out = []
        for k in sorted(set(got) | set(want), key=str):
            if k not in got or k not in want:
                out.append(f"{path}.{k}: {'missing' if k not in got else 'unexpected'}")
            else:
                out += mismatches(got[k], want[k], f"{path}.{k}", rel)
        return out
    if isinstance(want, list) and isinstance(got, list):
        if len(got) != len(want):
            return [f"{path}: {len(got)} items, golden {len(want)}"]
        return [
            m
            for i, (g, w) in enumerate(zip(got, want, strict=True))
            for m in mismatches(g, w, f"{path}[{i}]", rel)
        ]
    if isinstance(want, float) and isinstance(got, (int, float)) and not isinstance(got, bool):
        if math.isclose(got, want, rel_tol=rel, abs_tol=1e-12) or (got != got and want != want):
            return []
        return [f"{path}: {got!r}, golden {want!r}"]
    return [] if got == want else [f"{path}: {str(got)[:80]}, golden {str(want)[:80]}"]
