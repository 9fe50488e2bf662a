"""One-page terminal summaries of a processed recording and of a study."""

from __future__ import annotations

from typing import Any

__all__ = ["format_study", "format_summary"]


def _num(x: Any, fmt: str = ".2f", unit: str = "") -> str:
    if x is None or (isinstance(x, float) and x != x):
        return "-"
    if isinstance(x, (int, float)):
        return f"{x:{fmt}}{unit}"
    return str(x)


def _pct(block: Any) -> str:
    if not isinstance(block, dict):
        return str(block)
    return (
        f"{_num(block.get('mean'), '+.1f')} ± {_num(block.get('std'), '.1f')} %, "
        f"RMSE {_num(block.get('rmse'), '.1f')} %, "
        f"{_num(block.get('within_10'), '.1f')} % within ±10 %  (n={block.get('n')})"
    )


def format_summary(summary: dict, out_dir: object = None) -> str:
    """The terminal page of one recording's ``summary.json``."""
    c = summary.get("counts") or {}
    lines = [
        f"recording  {summary.get('recording')}  ({_num(summary.get('duration_s'), '.1f', ' s')})"
    ]
    lines.append(
        f"streams    depth {c.get('depth', 0)}  imu {c.get('imu', 0)}  fsr {c.get('heel_pressure', 0)}"
        f"  intensity {c.get('intensity', 0)}"
    )
    for name, st in (summary.get("streams") or {}).items():
        # Stamps that go back are taken in stamp order (a repeated one dropped): said here,
        # since the samples around them interpolate across what looks like a gap.
        back = st.get("non_increasing") or 0
        lines.append(
            f"  {name:<13} {_num(st.get('rate_hz'), '.1f', ' Hz'):>10}  gaps {st.get('gaps', 0)}"
            f"  max gap {_num(st.get('max_gap_s'), '.3f', ' s')}"
            + (f"  {back} stamp(s) not after the previous one (taken in stamp order)"
               if back else "")
        )
    g = summary.get("ground") or {}
    if g:
        lines.append(
            f"ground     ok {c.get('frames_ok', 0)}  no_plane {c.get('frames_no_plane', 0)}  "
            f"invalid {c.get('frames_invalid_frame', 0)}  ({_num(100 * g.get('ok_share', 0), '.1f')} % ok)"
        )
        h = g.get("height_m") or {}
        lines.append(f"  camera height  {_num(h.get('median'), '.3f', ' m')} median")
        inc = g.get("inclination_deg") or {}
        if inc:
            lines.append(
                f"  inclination    x {_num(inc['x']['mean'], '+.2f')} ± {_num(inc['x']['std'], '.2f')} deg"
                f"   y {_num(inc['y']['mean'], '+.2f')} ± {_num(inc['y']['std'], '.2f')} deg  (Table 4)"
            )
        vs = g.get("vs_truth") or {}
        ne = vs.get("normal_error_deg") or {}
        if ne:
            lines.append(
                f"  vs truth       normal error median {_num(ne.get('median'), '.2f')} deg, "
                f"p95 {_num(ne.get('p95'), '.2f')} deg; height error median "
                f"{_num((vs.get('height_error_mm') or {}).get('median'), '.1f', ' mm')}"
            )
        nc = vs.get("normal_error_camera_frame_deg") or {}
        if nc:
            lines.append(
                f"                 camera-frame normal error (no IMU error) median "
                f"{_num(nc.get('median'), '.2f')} deg, p95 {_num(nc.get('p95'), '.2f')} deg"
            )
        if vs.get("not_visible_frames"):
            lines.append(
                f"  no floor in view: {vs['not_visible_frames']} frames, "
                f"{_num(100 * vs.get('no_plane_share_when_not_visible', 0), '.1f')} % said no_plane"
            )
    ga = summary.get("gait") or {}
    if ga:
        lines.append(
            f"gait       heel strikes {ga.get('heel_strikes', '-')}  strides {ga.get('strides', '-')}"
            f" (excluded {ga.get('strides_excluded', '-')})  cadence "
            f"{_num(ga.get('cadence_strides_per_min'), '.1f', ' strides/min')}"
        )
        hs = ga.get("heel_strike_timing_vs_truth_ms")
        if hs:
            lines.append(
                f"  strike timing vs truth  median {_num(hs.get('median_abs_ms'), '.1f', ' ms')}"
                f"  ({hs.get('n_matched')}/{hs.get('n_truth')} matched)"
            )
        st = ga.get("self_trained_model")
        if st:
            lines.append(
                f"  phase model trained on the first {_num(st.get('train_until_s'), '.0f', ' s')}, "
                f"tested from {_num(st.get('test_from_s'), '.0f', ' s')} "
                f"({st.get('train_strides')} / {st.get('test_strides')} strides)"
            )
            for name, e in (st.get("by_features") or {}).items():
                if isinstance(e, dict):
                    lines.append(f"    {name:<11} honest  {_pct(e.get('honest_pct'))}")
                    if "honest_tracked_pct" in e:
                        lines.append(f"    {'':<11} tracked {_pct(e.get('honest_tracked_pct'))}")
                    if "thesis_pct" in e:
                        lines.append(f"    {'':<11} thesis  {_pct(e.get('thesis_pct'))}")
                    nx = e.get("next_strike_error_ms") or {}
                    if nx:
                        parts = [
                            f"{h.removesuffix('_before')} {_num(v.get('median_abs_ms'), '.0f', ' ms')}"
                            for h, v in nx.items()
                            if isinstance(v, dict)
                        ]
                        lines.append(
                            f"    {'':<11} next heel strike, median |error| at "
                            + ", ".join(parts)
                            + " before it"
                        )
        pm = ga.get("phase_model")
        if pm:
            lines.append(
                f"  phase model {pm.get('source')} ({pm.get('features')}): {_pct(pm.get('vs_labels_pct'))}"
            )
    t = summary.get("timing") or {}
    if t.get("frames_per_s"):
        per = t.get("ms_per_frame_by_stage") or {}
        stages = "  ".join(f"{k} {v:.2f}" for k, v in per.items())
        rate = ((summary.get("streams") or {}).get("depth") or {}).get("rate_hz") or 0.0
        rt = f" ({t['frames_per_s'] / rate:.1f}x real time)" if rate else ""
        e2e = t.get("end_to_end_frames_per_s")
        lines.append(
            f"speed      depth pass {_num(t.get('frames_per_s'), '.0f')} frames/s{rt}, whole run "
            f"{_num(e2e, '.0f')} frames/s; ms/frame: {stages}"
        )
    lines.append(f"total      {_num(t.get('total'), '.1f', ' s')}")
    for s in summary.get("skipped") or []:
        lines.append(f"skipped    {s}")
    for s in summary.get("notes") or []:
        lines.append(f"note       {s}")
    if out_dir is not None:
        figs = ", ".join(summary.get("figures") or []) or "none"
        files = " ".join(_written(out_dir))
        lines.append(f"outputs    {out_dir}/  ({files}; figures: {figs})")
    return "\n".join(lines)


def _written(out_dir: object) -> list[str]:
    """The main files the run wrote, from the folder's completion marker: a fixed list named
    recording.rrd after --no-rrd and gait.csv for a recording without IMU."""
    import json
    from pathlib import Path

    from vdga.pipeline._outputs import MARKER_NAME

    main = ("ground.csv", "gait.csv", "summary.json", "recording.rrd")
    try:
        done = set(json.loads((Path(str(out_dir)) / MARKER_NAME).read_text())["outputs"])
    except (OSError, ValueError, KeyError, TypeError):
        return [n for n in main if (Path(str(out_dir)) / n).is_file()]
    return [n for n in main if n in done]


def format_study(rows: list[dict]) -> str:
    """The study table as aligned text (one line per recording)."""
    head = ("recording", "status", "frames", "ok%", "strikes", "rmse%", "fps", "s", "reason")
    out = [head]
    for r in rows:
        ok = r.get("ok_share")
        out.append(
            (
                str(r.get("recording", ""))[-40:],
                r.get("status", ""),
                _num(r.get("depth_frames"), "d") if isinstance(r.get("depth_frames"), int) else "-",
                _num(100 * ok, ".1f") if isinstance(ok, (int, float)) else "-",
                str(r.get("heel_strikes") or "-"),
                _num(r.get("phase_rmse_pct_honest"), ".1f"),
                _num(r.get("frames_per_s"), ".0f"),
                _num(r.get("seconds"), ".1f"),
                str(r.get("reason", ""))[:60],
            )
        )
    widths = [max(len(row[i]) for row in out) for i in range(len(head))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=False)).rstrip() for row in out
    )
