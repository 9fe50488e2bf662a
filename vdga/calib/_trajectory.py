"""A smooth camera trajectory through noisy board poses (splines in time)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import BSpline, make_lsq_spline
from scipy.spatial.transform import Rotation, RotationSpline

from vdga._errors import CalibrationError

__all__ = ["CameraMotion", "CameraTrajectory"]

_ORDER = 5  # quintic: flatter passband than cubic at the same knot spacing


@dataclass(frozen=True)
class CameraMotion:
    """Camera motion at query times (board frame L, camera frame C).

    Attributes
    ----------
    R_board_cam : Rotation, length N
        Camera orientation (C vectors into L).
    omega_c_rad_s : ndarray, shape (N, 3)
        Angular velocity of the camera in frame C, rad/s.
    alpha_c_rad_s2 : ndarray, shape (N, 3)
        Angular acceleration in frame C, rad/s^2.
    p_board_m : ndarray, shape (N, 3)
        Camera centre in L, metres.
    a_board_m_s2 : ndarray, shape (N, 3)
        Acceleration of the camera centre in L, m/s^2.
    """

    R_board_cam: Rotation
    omega_c_rad_s: np.ndarray
    alpha_c_rad_s2: np.ndarray
    p_board_m: np.ndarray
    a_board_m_s2: np.ndarray


@dataclass(frozen=True)
class _Segment:
    t0: float
    t1: float
    rot: RotationSpline
    pos: BSpline
    acc: BSpline
    knots: np.ndarray


class CameraTrajectory:
    """Smoothing splines through the camera poses, split where the board was lost.

    Each segment (consecutive poses at most ``max_gap_s`` apart, at least ``min_segment_s``
    long) gets least-squares quintic B-splines, knots about every ``knot_spacing_s`` placed at
    quantiles of the frame times: of the position, and of the rotation vector relative to the
    segment's mean orientation. The smoothed orientation, sampled at 200 Hz, is then
    interpolated by a :class:`scipy.spatial.transform.RotationSpline`, whose first and second
    derivatives are the angular velocity and acceleration in the camera frame.

    Parameters
    ----------
    t_s : ndarray, shape (N,)
        Frame times, seconds (camera clock, any origin), increasing.
    R_board_cam : Rotation, length N
        Camera orientation per frame (C into L).
    p_board_m : ndarray, shape (N, 3)
        Camera centre per frame in L, metres.
    knot_spacing_s, max_gap_s, min_segment_s : float
        See :class:`CalibrationConfig`.
    """

    def __init__(
        self,
        t_s: np.ndarray,
        R_board_cam: Rotation,
        p_board_m: np.ndarray,
        *,
        knot_spacing_s: float = 0.15,
        max_gap_s: float = 0.2,
        min_segment_s: float = 1.0,
    ) -> None:
        t_s = np.asarray(t_s, dtype=np.float64)
        p_board_m = np.asarray(p_board_m, dtype=np.float64)
        if t_s.size < 2 or np.any(np.diff(t_s) <= 0):
            raise CalibrationError("camera poses need at least two strictly increasing stamps")
        breaks = np.flatnonzero(np.diff(t_s) > max_gap_s) + 1
        self.segments: list[_Segment] = []
        for idx in np.split(np.arange(t_s.size), breaks):
            if idx.size < 8 or t_s[idx[-1]] - t_s[idx[0]] < min_segment_s:
                continue
            self.segments.append(
                self._fit_segment(t_s[idx], R_board_cam[idx], p_board_m[idx], knot_spacing_s)
            )
        if not self.segments:
            raise CalibrationError(
                f"no stretch of at least {min_segment_s:g} s with the board in view "
                f"(gaps > {max_gap_s:g} s split the sequence)"
            )

    @staticmethod
    def _fit_segment(t: np.ndarray, R: Rotation, p: np.ndarray, spacing: float) -> _Segment:
        n_int = max(round((t[-1] - t[0]) / spacing) - 1, 0)
        # Interior knots at quantiles keep frames in every knot span (Schoenberg-Whitney)
        # even when a few frames are missing.
        n_int = min(n_int, t.size - _ORDER - 1)
        interior = np.quantile(t, np.linspace(0, 1, n_int + 2)[1:-1]) if n_int > 0 else []
        knots = np.r_[[t[0]] * (_ORDER + 1), interior, [t[-1]] * (_ORDER + 1)]
        ref = R.mean()
        rv = (ref.inv() * R).as_rotvec()
        rot_bs = make_lsq_spline(t, rv, knots, k=_ORDER)
        pos_bs = make_lsq_spline(t, p, knots, k=_ORDER)
        grid = np.linspace(t[0], t[-1], max(int(np.ceil((t[-1] - t[0]) * 200.0)) + 1, 4))
        rot = RotationSpline(grid, ref * Rotation.from_rotvec(rot_bs(grid)))
        return _Segment(float(t[0]), float(t[-1]), rot, pos_bs, pos_bs.derivative(2), knots)

    @property
    def span_s(self) -> list[tuple[float, float]]:
        """(start, end) of each segment, seconds."""
        return [(s.t0, s.t1) for s in self.segments]

    def segment_index(self, t_s: np.ndarray, margin_s: float = 0.0) -> np.ndarray:
        """Segment of each time (-1 outside all), keeping ``margin_s`` from segment ends."""
        t_s = np.asarray(t_s, dtype=np.float64)
        out = np.full(t_s.shape, -1, dtype=np.int64)
        for k, s in enumerate(self.segments):
            out[(t_s >= s.t0 + margin_s) & (t_s <= s.t1 - margin_s)] = k
        return out

    def motion(self, t_s: np.ndarray, segment: np.ndarray | None = None) -> CameraMotion:
        """Camera motion at times ``t_s`` (N,), clipped into each time's segment.

        Parameters
        ----------
        t_s : ndarray, shape (N,)
            Query times, seconds (camera clock).
        segment : ndarray, shape (N,), optional
            Segment of each query (from :meth:`segment_index`); default: looked up, and every
            query must lie in a segment.
        """
        t_s = np.asarray(t_s, dtype=np.float64)
        seg = self.segment_index(t_s) if segment is None else np.asarray(segment)
        if np.any(seg < 0):
            raise CalibrationError("camera motion queried outside the tracked segments")
        n = t_s.size
        rv = np.zeros((n, 3))
        om = np.zeros((n, 3))
        al = np.zeros((n, 3))
        p = np.zeros((n, 3))
        a = np.zeros((n, 3))
        for k, s in enumerate(self.segments):
            m = seg == k
            if not m.any():
                continue
            tk = np.clip(t_s[m], s.t0, s.t1)
            rv[m] = s.rot(tk).as_rotvec()
            om[m] = s.rot(tk, 1)
            al[m] = s.rot(tk, 2)
            p[m] = s.pos(tk)
            a[m] = s.acc(tk)
        return CameraMotion(Rotation.from_rotvec(rv), om, al, p, a)
