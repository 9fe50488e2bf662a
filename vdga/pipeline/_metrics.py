"""Ground metrics of a run: inclination (Table 4), quality, and errors against truth."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from vdga.pipeline._frames import STATUS_CODES

if TYPE_CHECKING:
    from vdga.pipeline._process import _Run

__all__ = ["ground_metrics", "match_stamps"]


def match_stamps(
    a_ns: np.ndarray, b_ns: np.ndarray, tol_ns: int = 1_000_000
) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs (i, j) with |a[i] - b[j]| <= tol_ns, b increasing; nearest match."""
    if a_ns.size == 0 or b_ns.size == 0:
        return np.zeros(0, int), np.zeros(0, int)
    j = (
        np.clip(np.searchsorted(b_ns, a_ns), 1, max(b_ns.size - 1, 1))
        if b_ns.size > 1
        else np.zeros(a_ns.size, int)
    )
    if b_ns.size > 1:
        left = j - 1
        pick = np.where(np.abs(a_ns - b_ns[left]) <= np.abs(b_ns[j] - a_ns), left, j)
    else:
        pick = j
    ok = np.abs(b_ns[pick] - a_ns) <= tol_ns
    return np.flatnonzero(ok), pick[ok]


def _stats(x: np.ndarray) -> dict[str, float] | None:
    x = x[np.isfinite(x)]
    if x.size == 0:
        return None
    return {
        "n": int(x.size),
        "mean": float(x.mean()),
        "std": float(x.std()),
        "median": float(np.median(x)),
        "p95": float(np.percentile(x, 95)),
    }


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between rows of unit vectors a and b (N, 3), degrees (arctan2: exact near 0)."""
    cross = np.linalg.norm(np.cross(a, b), axis=1)
    dot = np.einsum("ij,ij->i", a, b)
    return np.degrees(np.arctan2(cross, dot))


def ground_metrics(run: _Run) -> dict[str, Any]:
    """The ``ground`` section of summary.json (empty when there were no depth frames)."""
    fr = run.frames.arrays()
    n = fr["stamp_ns"].size
    if n == 0:
        return {}
    ok = fr["status"] == STATUS_CODES["ok"]
    nw = fr["normal_w"]
    has_w = ok & np.all(np.isfinite(nw), axis=1)
    out: dict[str, Any] = {
        "frames": int(n),
        "ok_share": float(ok.mean()),
        "height_m": _stats(fr["height_m"][ok]),
        "inlier_ratio": _stats(fr["inlier_ratio"][ok]),
        "ms_per_frame": _stats(fr["ms"]),
    }
    if has_w.any():
        ix = np.degrees(np.arctan2(-nw[has_w, 1], nw[has_w, 2]))
        iy = np.degrees(np.arctan2(nw[has_w, 0], nw[has_w, 2]))
        # Table 4 of the dissertation: mean +- std of the inclination about world x and y.
        out["inclination_deg"] = {
            "x": {"mean": float(ix.mean()), "std": float(ix.std())},
            "y": {"mean": float(iy.mean()), "std": float(iy.std())},
        }
        mean_n = nw[has_w].mean(axis=0)
        mean_n /= np.linalg.norm(mean_n)
        # Figure 28's error: angle of each estimate to the walk's average normal.
        out["normal_to_mean_deg"] = _stats(
            _angle_deg(nw[has_w], np.broadcast_to(mean_n, nw[has_w].shape))
        )
    truth = run.truth
    if truth is not None and truth.ground_plane is not None:
        out["vs_truth"] = _vs_truth(run, fr, ok, has_w)
    return out


def _vs_truth(run: _Run, fr: dict, ok: np.ndarray, has_w: np.ndarray) -> dict[str, Any]:
    truth = run.truth
    t_plane, abcd = truth.ground_plane
    t_plane = np.asarray(t_plane, dtype=np.int64)
    abcd = np.asarray(abcd, dtype=np.float64)
    i, j = match_stamps(fr["stamp_ns"], t_plane)
    res: dict[str, Any] = {"frames_matched": int(i.size)}
    if i.size == 0:
        return res
    visible = np.ones(i.size, bool)
    if truth.ground_visible is not None:
        tv, vis = truth.ground_visible
        iv, jv = match_stamps(fr["stamp_ns"][i], np.asarray(tv, dtype=np.int64))
        visible = np.zeros(i.size, bool)
        visible[iv] = np.asarray(vis, dtype=bool)[jv]
    n_true = abcd[j, :3] / np.linalg.norm(abcd[j, :3], axis=1, keepdims=True)
    d_true = abcd[j, 3] / np.linalg.norm(abcd[j, :3], axis=1)
    sel = has_w[i] & visible
    if sel.any():
        res["normal_error_deg"] = _stats(_angle_deg(fr["normal_w"][i[sel]], n_true[sel]))
        fr_err = np.full(fr["stamp_ns"].size, np.nan)
        fr_err[i[sel]] = _angle_deg(fr["normal_w"][i[sel]], n_true[sel])
        run.normal_error_truth_deg = fr_err
    if truth.camera_pose is not None:
        tc, T = truth.camera_pose
        ic, jc = match_stamps(fr["stamp_ns"][i], np.asarray(tc, dtype=np.int64))
        if ic.size:
            cam = np.asarray(T, dtype=np.float64)[jc, :3, 3]
            h_true = np.einsum("ij,ij->i", n_true[ic], cam) + d_true[ic]
            m = ok[i[ic]] & visible[ic]
            if m.any():
                res["height_error_mm"] = _stats(1e3 * np.abs(fr["height_m"][i[ic]][m] - h_true[m]))
                # The plane estimator alone, without the IMU's orientation error: the true
                # normal brought into the camera by the true pose, n_C = R_WC^T n_W.
                R_true = np.asarray(T, dtype=np.float64)[jc, :3, :3][m]
                n_c_true = np.einsum("nji,nj->ni", R_true, n_true[ic][m])
                res["normal_error_camera_frame_deg"] = _stats(
                    _angle_deg(fr["normal_c"][i[ic]][m], n_c_true)
                )
    res["visible_frames"] = int(visible.sum())
    res["ok_share_when_visible"] = float(ok[i][visible].mean()) if visible.any() else None
    if (~visible).any():
        # Where no floor is in range the right answer is no plane, not a wrong one.
        res["not_visible_frames"] = int((~visible).sum())
        res["no_plane_share_when_not_visible"] = float((~ok[i][~visible]).mean())
    return res
