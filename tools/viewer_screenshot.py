"""Picture of the Rerun viewer on a simulated hallway walk, for the README.

1. simulate a short hallway walk (or take ``--recording``) and process it as ``vdga view``
   does into a ``.rrd`` (with vdga's blueprint);
2. serve that file with Rerun's own web viewer (``rerun --serve-web FILE.rrd``, the viewer
   that ships in the rerun-sdk wheel) and photograph it in headless Chromium (WebGL through
   SwiftShader), driven by Playwright with the system's Chromium (no browser download:
   ``pip install playwright``, ``apt-get install chromium``);
3. where that is not possible, draw a matplotlib figure of the same views instead
   (``--figure`` forces it).

    .venv/bin/python tools/viewer_screenshot.py -o docs/img/viewer_hallway.png
    /path/with/playwright/python tools/viewer_screenshot.py --figure -o fig.png

Run with a Python that has both vdga and playwright, or pass ``--browser-python`` (a Python
that has playwright) to take only the photograph in that interpreter.
"""

from __future__ import annotations

import argparse
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# Runs in the browser-driving interpreter: argv = url, out.png, wait_s, width, height, chromium.
_SHOOT = r"""
import sys, time
from playwright.sync_api import sync_playwright
url, out, wait_s, w, h, exe = sys.argv[1], sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), int(sys.argv[5]), sys.argv[6]
flags = ["--no-sandbox", "--disable-quic", "--no-first-run", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--use-angle=swiftshader",
         "--enable-unsafe-swiftshader", "--ignore-gpu-blocklist"]
errors = []
with sync_playwright() as p:
    b = p.chromium.launch(executable_path=exe, headless=True, args=flags)
    page = b.new_page(viewport={"width": w, "height": h})
    page.on("console", lambda m: errors.append(m.text) if "crashed" in m.text.lower() else None)
    page.goto(url)
    time.sleep(wait_s)
    page.screenshot(path=out)
    b.close()
if errors:
    sys.exit("viewer crashed: " + errors[0][:200])
"""


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def make_rrd(recording: Path, rrd: Path, max_rate: float) -> None:
    """Process a recording into an .rrd as ``vdga view`` does."""
    from vdga.pipeline import BagSource, run_stream
    from vdga.viz import RerunVisualizer, open_recording_stream

    with BagSource(recording, preload_series=True) as src:
        rec, _ = open_recording_stream(save=rrd, recording_name=recording.name)
        viz = RerunVisualizer(rec, max_visual_rate_hz=max_rate or None)
        stats = run_stream(src, viz)
        viz.close()
        rec.disconnect()
    print(f"{rrd}: {stats.frames_processed} frames, ground ok {stats.frames_ok}", file=sys.stderr)


def shoot_web_viewer(
    rrd: Path, out: Path, *, browser_python: str, wait_s: float, size: tuple[int, int]
) -> None:
    """Serve ``rrd`` with Rerun's web viewer and photograph it in headless Chromium."""
    from vdga.viz import find_viewer

    viewer = find_viewer()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if viewer is None or chromium is None:
        raise RuntimeError(f"needs the rerun viewer ({viewer}) and chromium ({chromium})")
    web_port, grpc_port = _free_port(), _free_port()
    env = dict(os.environ, RERUN_ANALYTICS="false")
    server = subprocess.Popen(
        [viewer, "--serve-web", "--web-viewer-port", str(web_port), "--port", str(grpc_port),
         str(rrd)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env,
        # Own process group: the `rerun` entry point is a wrapper that starts the viewer
        # binary as a child, which must be stopped with it.
        start_new_session=True,
    )  # fmt: skip
    try:
        url = f"http://127.0.0.1:{web_port}"
        for _ in range(100):  # wait for the web server
            try:
                with socket.create_connection(("127.0.0.1", web_port), timeout=0.2):
                    break
            except OSError:
                time.sleep(0.1)
        # renderer=webgl: WebGPU on a software adapter crashes this viewer version.
        page = f"{url}/?renderer=webgl&url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc_port}%2Fproxy"
        subprocess.run(
            [browser_python, "-c", _SHOOT, page, str(out), str(wait_s), str(size[0]),
             str(size[1]), chromium],
            check=True, timeout=wait_s + 120,
        )  # fmt: skip
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(timeout=10)


def draw_figure(recording: Path, rrd: Path, out: Path) -> None:
    """The same views as a matplotlib figure (when no browser can render the viewer)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vdga.io import open_recording
    from vdga.records import StreamKind
    from vdga.viz import Paths, read_rrd_series

    with open_recording(recording) as rec:
        truth = rec.read_truth()
        frames = [r for r, _ in zip(rec.stream({StreamKind.DEPTH}), range(90), strict=False)]
    depth = frames[-1].depth_m
    fig = plt.figure(figsize=(16, 9), constrained_layout=True)
    grid = fig.add_gridspec(6, 5)
    ax3 = fig.add_subplot(grid[:4, :3], projection="3d")
    if truth.camera_pose is not None:
        p = truth.camera_pose.values[:, :3, 3]
        ax3.plot(p[:, 0], p[:, 1], p[:, 2], color="tab:blue", lw=1, label="camera (truth)")
    ax3.set(xlabel="x east (m)", ylabel="y north (m)", zlabel="z up (m)", title="World (W, ENU)")
    ax3.legend(loc="upper left")
    ax_d = fig.add_subplot(grid[4:, :3])
    im = ax_d.imshow(depth, cmap="turbo")
    fig.colorbar(im, ax=ax_d, label="depth (m)")
    ax_d.set(title="Depth (m)", xticks=[], yticks=[])
    panels = [
        (Paths.GYRO, "Gyro (rad/s, S)"), (Paths.ACCEL, "Accel (m/s², S)"),
        (Paths.FSR, "Heel FSR (V)"), (Paths.PHASE_REF, "Gait phase (reference)"),
        (Paths.INCL_X, "Ground inclination about x (deg)"), (Paths.HEIGHT, "Camera height (m)"),
    ]  # fmt: skip
    t0 = None
    for i, (ent, title) in enumerate(panels):
        ax = fig.add_subplot(grid[i, 3:])
        try:
            t, v = read_rrd_series(rrd, ent)
        except Exception:  # an entity this recording lacks: leave its panel empty
            ax.set_title(title + " (none)", fontsize=9)
            continue
        t0 = t[0] if t0 is None else t0
        ax.plot((t - t0) / 1e9, v, lw=0.8)
        if ent == Paths.FSR:
            try:
                ts, vs = read_rrd_series(rrd, Paths.HEEL_STRIKE)
                ax.plot((ts - t0) / 1e9, vs[:, 0], "v", color="tab:red", ms=5)
            except Exception:
                pass
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
    fig.suptitle(f"vdga view {recording.name} (figure of the Rerun views)")
    fig.savefig(out, dpi=100)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", type=Path, default=Path("viewer_hallway.png"))
    ap.add_argument("--recording", type=Path, help="recording to show (default: simulate)")
    ap.add_argument("--duration", type=float, default=10.0, help="simulated walk length, s")
    ap.add_argument("--terrain", default="hallway")
    ap.add_argument("--max-rate", type=float, default=15.0)
    ap.add_argument("--wait", type=float, default=25.0, help="seconds for the viewer to load")
    ap.add_argument("--size", default="1600x900")
    ap.add_argument("--browser-python", default=sys.executable,
                    help="a Python with playwright (default: this one)")  # fmt: skip
    ap.add_argument("--figure", action="store_true", help="draw the matplotlib figure only")
    ap.add_argument("--keep-rrd", type=Path, help="also keep the .rrd here")
    args = ap.parse_args(argv)
    size = tuple(int(x) for x in args.size.split("x"))

    with tempfile.TemporaryDirectory(prefix="vdga-shot-") as tmp:
        tmp = Path(tmp)
        recording = args.recording
        if recording is None:
            from vdga.sim import WalkConfig, simulate_walk

            recording = tmp / f"{args.terrain}.bag"
            simulate_walk(recording, WalkConfig(terrain=args.terrain, duration_s=args.duration,
                                                seed=1))  # fmt: skip
        rrd = tmp / "view.rrd"
        make_rrd(recording, rrd, args.max_rate)
        if args.keep_rrd:
            shutil.copy(rrd, args.keep_rrd)
        args.out.parent.mkdir(parents=True, exist_ok=True)
        if not args.figure:
            try:
                shoot_web_viewer(rrd, args.out, browser_python=args.browser_python,
                                 wait_s=args.wait, size=size)  # fmt: skip
                print(f"wrote {args.out} (Rerun web viewer, headless Chromium)")
                return 0
            except (RuntimeError, OSError, subprocess.SubprocessError) as exc:
                print(f"web viewer screenshot failed ({exc}); drawing a figure", file=sys.stderr)
        draw_figure(recording, rrd, args.out)
        print(f"wrote {args.out} (matplotlib figure of the same views)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
