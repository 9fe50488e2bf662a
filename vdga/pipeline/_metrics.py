"""Ground metrics of a run: inclination (Table 4), quality, and errors against truth."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from vdga.ground import STATUS_CODES

__all__ = ["FrameErrors", "ground_metrics", "match_stamps"]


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


def ground_metrics(frames, errors: FrameErrors | None = None) -> dict[str, Any]:
    """The ``ground`` section of summary.json (empty when there were no depth frames), from
    the run's per-frame columns (``frames``, a SpillColumns or None) read back one or two at
    a time, with the errors against the truth when ``errors`` holds some."""
    n = frames.n if frames is not None else 0
    if n == 0:
        return {}
    from vdga.ground import inclinations_deg

    ok = frames.column("status") == STATUS_CODES["ok"]
    out: dict[str, Any] = {
        "frames": int(n),
        "ok_share": float(ok.mean()),
        "height_m": _stats(frames.column("height_m")[ok]),
        "inlier_ratio": _stats(frames.column("inlier_ratio")[ok]),
        "ms_per_frame": _stats(frames.column("ms")),
    }
    nw = frames.column("normal_w")
    has_w = ok & np.all(np.isfinite(nw), axis=1)
    if has_w.any():
        nw = nw[has_w]
        ix, iy = inclinations_deg(nw)
        # Table 4 of the dissertation: mean +- std of the inclination about world x and y.
        out["inclination_deg"] = {
            "x": {"mean": float(ix.mean()), "std": float(ix.std())},
            "y": {"mean": float(iy.mean()), "std": float(iy.std())},
        }
        del ix, iy
        mean_n = nw.mean(axis=0)
        mean_n /= np.linalg.norm(mean_n)
        # Figure 28's error: angle of each estimate to the walk's average normal.
        out["normal_to_mean_deg"] = _stats(_angle_deg(nw, np.broadcast_to(mean_n, nw.shape)))
    del nw
    if errors is not None and errors.store is not None:
        out["vs_truth"] = errors.summary(ok, has_w)
    return out


class FrameErrors:
    """Per-frame errors against the simulator's truth, a segment at a time, into columns
    (``matched``, ``visible``, ``normal_err_deg``, ``height_err_mm``,
    ``normal_c_err_deg``; NaN where not defined), summarised at the end."""

    _SPEC: ClassVar[dict] = {
        "matched": (np.int8, ()),
        "visible": (np.int8, ()),
        "normal_err_deg": (np.float64, ()),
        "height_err_mm": (np.float64, ()),
        "normal_c_err_deg": (np.float64, ()),
    }

    def __init__(self, store: Callable[[str, dict], Any]) -> None:
        self._new_store = store  # store(name, spec): a column file of the run
        self.store = None
        self.has_pose = False

    def add(self, data) -> None:
        """The errors of one segment's own frames (nothing without truth planes)."""
        truth = data.truth
        if data.frames is None or truth is None or truth.ground_plane is None:
            return
        if self.store is None:
            self.store = self._new_store("frame_errors", self._SPEC)
        fr = data.core("frames")
        nf = fr["stamp_ns"].size
        cols = {
            "matched": np.zeros(nf, np.int8),
            "visible": np.zeros(nf, np.int8),
            "normal_err_deg": np.full(nf, np.nan),
            "height_err_mm": np.full(nf, np.nan),
            "normal_c_err_deg": np.full(nf, np.nan),
        }
        ok = fr["status"] == STATUS_CODES["ok"]
        has_w = ok & np.all(np.isfinite(fr["normal_w"]), axis=1)
        t_plane, abcd = truth.ground_plane
        t_plane = np.asarray(t_plane, dtype=np.int64)
        abcd = np.asarray(abcd, dtype=np.float64)
        i, j = match_stamps(fr["stamp_ns"], t_plane)
        if i.size:
            cols["matched"][i] = 1
            visible = np.ones(i.size, bool)
            if truth.ground_visible is not None:
                tv, vis = truth.ground_visible
                iv, jv = match_stamps(fr["stamp_ns"][i], np.asarray(tv, dtype=np.int64))
                visible = np.zeros(i.size, bool)
                visible[iv] = np.asarray(vis, dtype=bool)[jv]
            cols["visible"][i] = visible
            n_true = abcd[j, :3] / np.linalg.norm(abcd[j, :3], axis=1, keepdims=True)
            d_true = abcd[j, 3] / np.linalg.norm(abcd[j, :3], axis=1)
            sel = has_w[i] & visible
            if sel.any():
                cols["normal_err_deg"][i[sel]] = _angle_deg(fr["normal_w"][i[sel]], n_true[sel])
            if truth.camera_pose is not None:
                self.has_pose = True
                tc, T = truth.camera_pose
                ic, jc = match_stamps(fr["stamp_ns"][i], np.asarray(tc, dtype=np.int64))
                if ic.size:
                    cam = np.asarray(T, dtype=np.float64)[jc, :3, 3]
                    h_true = np.einsum("ij,ij->i", n_true[ic], cam) + d_true[ic]
                    m = ok[i[ic]] & visible[ic]
                    if m.any():
                        rows = i[ic][m]
                        cols["height_err_mm"][rows] = 1e3 * np.abs(fr["height_m"][rows] - h_true[m])
                        # The plane estimator alone, without the IMU's orientation error: the
                        # true normal brought into the camera by the true pose, n_C = R_WC^T n_W.
                        R_true = np.asarray(T, dtype=np.float64)[jc, :3, :3][m]
                        n_c_true = np.einsum("nji,nj->ni", R_true, n_true[ic][m])
                        cols["normal_c_err_deg"][rows] = _angle_deg(fr["normal_c"][rows], n_c_true)
        self.store.extend(**cols)

    def summary(self, ok: np.ndarray, has_w: np.ndarray) -> dict[str, Any]:
        """The ``vs_truth`` section (``ok`` and ``has_w`` (N,) per frame of the run)."""
        st = self.store
        matched = st.column("matched").astype(bool)
        res: dict[str, Any] = {"frames_matched": int(matched.sum())}
        if not matched.any():
            return res
        for key, col in (
            ("normal_error_deg", "normal_err_deg"),
            ("height_error_mm", "height_err_mm"),
            ("normal_error_camera_frame_deg", "normal_c_err_deg"),
        ):
            x = st.column(col)
            if np.isfinite(x).any():
                res[key] = _stats(x)
        visible = st.column("visible").astype(bool)  # False where not matched
        res["visible_frames"] = int(visible.sum())
        res["ok_share_when_visible"] = float(ok[visible].mean()) if visible.any() else None
        hidden = matched & ~visible
        if hidden.any():
            # Where no floor is in range the right answer is no plane, not a wrong one.
            res["not_visible_frames"] = int(hidden.sum())
            res["no_plane_share_when_not_visible"] = float((~ok[hidden]).mean())
        return res
