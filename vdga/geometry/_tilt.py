"""Removal of a slowly varying tilt (inclination) bias from a fused IMU orientation.

A magnetometer-aided fusion such as the BNO055's reports ``R_WS_meas = R_delta(t) R_WS_true``
with a tilt ``R_delta`` of a few degrees about the world's horizontal axes that drifts over
tens of seconds (dissertation Table 4). The accelerometer reveals it: over whole strides of
walking the world acceleration averages to ~0, so the low-passed world specific force
``L[R_WS_meas a_S]`` must be ``g e_z``; its horizontal part is ``g (theta_y, -theta_x)`` for
a small tilt ``theta`` plus the accelerometer's own bias seen through the orientation. No
assumption on the ground is made (the floor's slope never enters), so ramps and stairs keep
their slope.

Model, solved by linear least squares (re-linearised twice, so the small-angle step does not
limit the accuracy)::

    L[R_c(t) (a_S(t) - b_S)]_xy = 0,   R_c(t) = R_delta(t)^-1 R_WS_meas(t)
    R_delta(t) = exp([theta_x(t), theta_y(t), 0]^),  theta piecewise linear on knots

with ``L`` a Gaussian low-pass (it removes the stride's periodic accelerations; the tilt is
*modelled through* ``L`` rather than read off ``L``'s output, so the low-pass does not blur
the tilt's own variation), a second-difference penalty on ``theta`` and a ridge prior on the
constant accelerometer bias ``b_S``. Samples where the walking heading turns (a turn's
centripetal acceleration is a real horizontal acceleration, not tilt) are down-weighted.
Yaw is unobservable here and left untouched.
"""

from __future__ import annotations

import numpy as np
from scipy import sparse
from scipy.ndimage import gaussian_filter1d
from scipy.spatial.transform import Rotation

from vdga._errors import InputError
from vdga.base import Estimator, check_is_fitted
from vdga.conventions import GRAVITY_M_S2, MAX_ACCEL_BIAS_M_S2, NS_PER_S

# The fit's helpers; the low-pass and basis names that only tests use are re-exported here.
from vdga.geometry._tilt_fit import (  # noqa: F401
    _filtered_hat_basis,
    _hat_basis,
    _lowpass,
    _piecewise_linear,
    _solve_normal,
    _stride_mean,
    _tilt_rotation,
    _WindowedLowpass,
    stride_period_s,
)

__all__ = ["TiltBiasCorrector"]

_SAMPLE_BLOCK = 8192  # samples per block of the fit's equations (bounded memory)
_MIN_VARYING_INTERVALS = 3  # shorter series (in knot intervals) get one constant tilt


class TiltBiasCorrector(Estimator):
    """Estimate and remove a slowly varying tilt bias of a fused IMU orientation ``R_WS``.

    Parameters
    ----------
    lowpass_sigma_s : float
        Standard deviation of the Gaussian low-pass ``L`` applied to the world specific force,
        seconds. It must span strides (the stride's accelerations at >= 0.7 Hz are attenuated
        by ``exp(-2 pi^2 sigma^2 f^2)``); 2 s measured best on simulated walks.
    knot_spacing_s : float
        Spacing of the tilt's piecewise-linear knots, seconds (the tilt may change this fast).
    smoothness : float
        Weight of the second-difference penalty on the tilt knots (larger = smoother tilt).
    accel_bias_prior : float
        Weight of the ridge prior pulling the accelerometer bias ``b_S`` to 0; ``None``
        disables bias estimation (``b_S = 0``). On straight walks the bias is barely
        observable (only turns separate it from tilt), so the prior keeps it small.
    accel_bias_m_s2 : array-like of 3 floats or None
        A known accelerometer bias in S, m/s^2 (measured = true + bias), e.g. from
        ``vdga calibrate-accel`` (:func:`vdga.io.read_accel_bias`). It is subtracted and held
        fixed (``accel_bias_prior`` is then not used): on a straight walk the walk cannot tell
        the bias from a tilt (tools/eval_tilt_bias.py, 8 seeds x 60 s straight walks: the
        orientation's inclination error after tilt correction and smoothing, pooled median,
        0.41 deg with the bias estimated from the walk, 0.14 deg with a calibrated one;
        docs/ground.md).
    turn_rate_scale_rad_s : float
        Samples are weighted by ``1 / (1 + (w / scale)^2)`` with ``w`` the low-passed rate of
        change of the walking heading (the heading of S's y axis, the shank's sagittal
        rotation axis), rad/s: turns carry real centripetal acceleration.
    edge_power : float
        Equations are weighted by ``gain^edge_power``, ``gain`` being the Gaussian's
        unnormalised gain at that sample (1 inside the series, 1/2 at its ends, where fewer
        strides are averaged). 0 weights all alike; 8 measured best (p95 error of 60 s
        walks 2.0 -> 1.7 deg).
    stride_average : bool
        Before the Gaussian, average over exactly one local stride (period from the
        autocorrelation of ``|a_S|``), which cancels the stride's periodic accelerations
        exactly and loses only half a stride at each end of the series.
    causal : bool
        False: one non-causal (centred) fit over the whole series (offline processing).
        True: a live variant: every ``update_s`` the tilt is refitted on the last
        ``history_s`` of data only, and its value at the window's end is held until the next
        update (no future samples are used; the first ``history_s`` uses what exists).
        Measured: about 3x less accurate than the centred fit (the end of a window is
        poorly constrained); use it only where the orientation is needed live.
    update_s : float
        Causal variant: update interval, seconds.
    history_s : float
        Causal variant: length of the trailing window, seconds.
    causal_lag_s : float
        Causal variant: the value held is the fit's tilt this long before the window's end,
        seconds (the last seconds of a window see only part of the low-pass; 2 s measured
        best).
    min_duration_s : float
        Shortest series accepted by :meth:`fit`, seconds.
    apply : {"evidence", "always"}
        ``"evidence"``: the fitted tilt is applied only when the walk supports it: its mean
        exceeds ``significance`` times its standard deviation (:attr:`tilt_sd_deg_`), or the
        knots' spread about the mean exceeds ``variation_significance`` times the fit's
        residual rms; otherwise the tilt is zero and
        :meth:`correct` returns the orientation unchanged. ``"always"``: the fit as is (the
        behaviour before issue 14: on unbiased 10-60 s walks it put a 0.4-0.7 deg median
        error into a perfect orientation). Series shorter than 4 knot intervals get one
        constant tilt either way.
    accel_bias_sd_m_s2 : float
        Prior standard deviation of the (unknown) accelerometer bias per axis, m/s^2: a bias
        ``b`` looks like a tilt of ``b / g`` wherever the walk cannot tell them apart (a
        straight walk), so it enters the tilt's uncertainty (scaled by how much of it the
        walk's turns resolve). Not used with ``accel_bias_m_s2``. 0.08: the simulated
        population's devices (0.01-0.15 m/s^2 per axis) put up to 1.2 deg of apparent tilt
        into an unbiased orientation on a 10 s walk, which 0.05 let through.
    significance : float
        The mean's test threshold in standard deviations (2.5: a 2-D estimate of a zero tilt
        exceeds it 4.4 % of the time, if its standard deviation is right).
    variation_significance : float
        The variation's test: the knots' spread about their mean must exceed this many
        times the fit's residual rms (as a tilt).

    Attributes
    ----------
    knot_ns_ : ndarray, shape (K,), int64
        Instants at which the tilt is given (IMU clock, ns): the knots (centred) or the update
        instants (causal).
    tilt_rad_ : ndarray, shape (K, 2)
        Tilt ``R_delta`` as a rotation vector about world x and y, radians, at ``knot_ns_``.
    accel_bias_m_s2_ : ndarray, shape (3,)
        Estimated accelerometer bias in S, m/s^2 (the last window's, causal).
    tilt_rms_deg_ : float
        RMS tilt magnitude over the knots, degrees (of the applied tilt: 0 when not applied).
    tilt_fit_rad_ : ndarray, shape (K, 2)
        The fitted tilt at ``knot_ns_`` before the decision, radians.
    applied_ : bool
        Whether the fitted tilt is applied (``tilt_rad_`` is ``tilt_fit_rad_``, else zeros).
    tilt_mean_deg_ : ndarray, shape (2,)
        The fitted tilt's mean over the knots about world x and y, degrees.
    tilt_estimate_deg_ : float
        Its magnitude, degrees.
    tilt_sd_deg_ : float
        Standard deviation of that mean per axis, degrees:
        ``hypot(tilt_sd_data_deg_, tilt_sd_accel_bias_deg_)``.
    tilt_sd_data_deg_ : float
        Its share from the data: the knots' spread over sqrt(knots) and the fit's residuals
        over sqrt(independent low-pass windows), degrees.
    tilt_sd_accel_bias_deg_ : float
        Its share from an unknown accelerometer bias (``accel_bias_sd_m_s2 / g`` times the
        square root of the share of its prior variance the walk leaves), degrees.
    tilt_spread_deg_ : float
        RMS per axis of the knots about their mean, degrees (a varying tilt's size).
    residual_deg_ : float
        RMS of the fit's residuals (low-passed world horizontal specific force it does not
        explain), as a tilt, degrees.
    n_samples_ : int
        Finite IMU samples used.
    """

    def __init__(
        self,
        *,
        lowpass_sigma_s: float = 2.0,
        knot_spacing_s: float = 5.0,
        smoothness: float = 1.0,
        accel_bias_prior: float | None = 1.0,
        accel_bias_m_s2=None,
        turn_rate_scale_rad_s: float = 0.05,
        edge_power: float = 8.0,
        stride_average: bool = True,
        causal: bool = False,
        update_s: float = 1.0,
        history_s: float = 20.0,
        causal_lag_s: float = 2.0,
        min_duration_s: float = 4.0,
        apply: str = "evidence",
        accel_bias_sd_m_s2: float = 0.08,
        significance: float = 2.5,
        variation_significance: float = 2.8,
    ) -> None:
        self.lowpass_sigma_s = lowpass_sigma_s
        self.knot_spacing_s = knot_spacing_s
        self.smoothness = smoothness
        self.accel_bias_prior = accel_bias_prior
        self.accel_bias_m_s2 = accel_bias_m_s2
        self.turn_rate_scale_rad_s = turn_rate_scale_rad_s
        self.edge_power = edge_power
        self.stride_average = stride_average
        self.causal = causal
        self.update_s = update_s
        self.history_s = history_s
        self.causal_lag_s = causal_lag_s
        self.min_duration_s = min_duration_s
        self.apply = apply
        self.accel_bias_sd_m_s2 = accel_bias_sd_m_s2
        self.significance = significance
        self.variation_significance = variation_significance

    # ------------------------------------------------------------------ validation
    def _check_settings(self) -> None:
        for name in ("lowpass_sigma_s", "knot_spacing_s", "update_s", "history_s"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise InputError(f"{name} must be a positive number, got {v!r}")
        if not (np.isfinite(self.edge_power) and self.edge_power >= 0):
            raise InputError(f"edge_power must be >= 0, got {self.edge_power!r}")
        if not (np.isfinite(self.causal_lag_s) and self.causal_lag_s >= 0):
            raise InputError(f"causal_lag_s must be >= 0, got {self.causal_lag_s!r}")
        if self.apply not in ("evidence", "always"):
            raise InputError(f"apply must be 'evidence' or 'always', got {self.apply!r}")
        for name in ("accel_bias_sd_m_s2", "significance", "variation_significance"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"{name} must be a number >= 0, got {v!r}")
        if not (np.isfinite(self.smoothness) and self.smoothness >= 0):
            raise InputError(f"smoothness must be >= 0, got {self.smoothness!r}")
        if self.accel_bias_prior is not None and not (
            np.isfinite(self.accel_bias_prior) and self.accel_bias_prior > 0
        ):
            raise InputError(f"accel_bias_prior must be > 0 or None, got {self.accel_bias_prior!r}")
        self._known_bias()

    def _known_bias(self) -> np.ndarray | None:
        if self.accel_bias_m_s2 is None:
            return None
        try:
            b = np.asarray(self.accel_bias_m_s2, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            b = np.full(1, np.nan)
        if b.shape != (3,) or not np.all(np.isfinite(b)) or np.max(np.abs(b)) > MAX_ACCEL_BIAS_M_S2:
            raise InputError(
                f"accel_bias_m_s2 must be 3 finite numbers in m/s^2 (|b| <= {MAX_ACCEL_BIAS_M_S2:g}), "
                f"got {self.accel_bias_m_s2!r}"
            )
        return b

    @staticmethod
    def _clean(stamp_ns, quat_xyzw, accel_m_s2=None):
        t = np.asarray(stamp_ns)
        q = np.asarray(quat_xyzw, dtype=np.float64)
        if t.ndim != 1 or q.shape != (t.size, 4):
            raise InputError(
                f"need stamps (N,) and quaternions (N, 4), got {t.shape} and {q.shape}"
            )
        if t.dtype.kind not in "iu":
            raise InputError(f"stamps must be integer nanoseconds, got dtype {t.dtype}")
        ok = np.all(np.isfinite(q), axis=1) & (np.linalg.norm(q, axis=1) > 1e-9)
        a = None
        if accel_m_s2 is not None:
            a = np.asarray(accel_m_s2, dtype=np.float64)
            if a.ndim != 2 or a.shape[0] != t.size or a.shape[1] not in (3, 6):
                raise InputError(f"need accelerations (N, 3) with N = {t.size}, got {a.shape}")
            ok &= np.all(np.isfinite(a), axis=1)
        if ok.all() and t.size and np.all(np.diff(t) > 0):
            # Already clean (the usual case): no copies of a whole series.
            return t.astype(np.int64, copy=False), q, a
        order = np.argsort(t, kind="stable")
        order = order[ok[order]]
        t = t[order].astype(np.int64)
        keep = np.concatenate([[True], np.diff(t) > 0]) if t.size else np.zeros(0, bool)
        return t[keep], q[order][keep], (a[order][keep] if a is not None else None)

    # ------------------------------------------------------------------ core fit
    def _solve(self, t_s, q_meas: np.ndarray, a, fs_hz, b0):
        """One centred fit on a series (``q_meas``: R_WS_meas, (N, 4) xyzw): knots (K,) s,
        tilt (K, 2) rad, bias (3,)."""
        n = t_s.size
        span = t_s[-1] - t_s[0]
        # A walk shorter than ~4 knot intervals cannot tell a varying tilt from its changes
        # of speed (a 0.1 m/s^2 mean acceleration is a 0.6 deg tilt) and its end knots see
        # half a low-pass only (they swung by +-2 deg on 10 s walks): one constant tilt.
        # (Not the causal variant's windows: their end is what is used, and is tuned as is.)
        short = not self.causal and span < _MIN_VARYING_INTERVALS * self.knot_spacing_s
        nk = 2 if short else max(2, int(np.ceil(span / self.knot_spacing_s)) + 1)
        knots = np.linspace(t_s[0], t_s[-1], nk)
        sig = self.lowpass_sigma_s * fs_hz
        if self.stride_average:
            # A moving mean over exactly one local stride cancels the stride's periodic
            # accelerations (all harmonics) with half a stride lost at each end, then the
            # Gaussian removes what varies from stride to stride.
            half = 0.5 * stride_period_s(t_s, a, fs_hz) * fs_hz
            valid = (np.arange(n) + 0.5 - half >= 0) & (np.arange(n) + 0.5 + half <= n)
        else:
            half = None
            valid = np.ones(n, dtype=bool)
        # The equations are decimated to ~10 Hz after the low-pass: neighbours are redundant.
        step = max(1, round(fs_hz / 10.0))
        # L(B) at the decimated rows, as a sparse matrix: a knot's filtered hat is zero
        # beyond its support widened by the stride mean and the Gaussian's radius, so each
        # block of knots is filtered on that window only (the dense (N, K) basis grows with
        # the square of the series' length: hundreds of MB on a 10-minute series).
        LBs = _filtered_hat_basis(t_s, knots, half, sig, step)
        # Near the ends the low-pass sees a truncated window (its unnormalised gain drops
        # to 1/2): those equations average fewer strides, so they count less and the
        # smoothness prior carries the tilt from the interior.
        edge_w = gaussian_filter1d(np.ones(n), sig, mode="constant") ** self.edge_power
        est_b = self.accel_bias_prior is not None and self.accel_bias_m_s2 is None
        theta = np.zeros((nk, 2))
        b = np.array(b0, dtype=float) if est_b else np.zeros(3)
        g = GRAVITY_M_S2
        Lw = _WindowedLowpass(n, half, sig, step)
        B_rows = LBs.tocsr()
        # The priors' normal matrix: the second-difference penalty on each tilt component
        # and the ridge on the bias. Sparse, like the data's (a knot's filtered hat meets
        # only a few neighbours): the dense (2K+3)^2 system grew with the square of the
        # length (~100 MB of transients on a 60-minute walk at 5 s knots).
        D = sparse.diags([1.0, -2.0, 1.0], [0, 1, 2], shape=(max(nk - 2, 0), nk))
        DtD = (self.smoothness * g) ** 2 * (D.T @ D)
        if short:  # the two knots held equal (a stiff first difference)
            D1 = sparse.diags([1.0, -1.0], [0, 1], shape=(1, nk))
            DtD = DtD + (1e3 * g) ** 2 * (D1.T @ D1)
        RtR = sparse.block_diag(
            [DtD, DtD, (self.accel_bias_prior or 1.0) ** 2 * sparse.eye(3)], format="csc"
        )
        self._last_blocks = []
        for it in range(3):
            last = it == 2
            blocks = []
            # The equations block by block of samples (each with the filter's margin on both
            # sides): the per-sample rotations and their low-passed copies of a whole
            # 10-minute series took ~30 MB, growing with its length.
            BtWB = sparse.csr_matrix((nk, nk))
            Cx = np.zeros((nk, 3))  # theta_x-bias coupling
            Cy = np.zeros((nk, 3))  # theta_y-bias coupling
            Gbb = np.zeros((3, 3))
            rhs = np.zeros(2 * nk + 3)
            w_sum = 0.0
            for c0 in range(0, n, _SAMPLE_BLOCK):
                c1 = min(n, c0 + _SAMPLE_BLOCK)
                w0, w1 = max(c0 - Lw.margin, 0), min(c1 + Lw.margin, n)
                sl = slice(w0, w1)
                # R_WS_meas of the window only (a whole series' Rotation is another copy).
                R_meas = Rotation.from_quat(q_meas[sl])
                R_c = _tilt_rotation(_piecewise_linear(t_s[sl], knots, theta)).inv() * R_meas
                M = R_c.as_matrix()  # (W, 3, 3)
                m = np.einsum("nij,nj->ni", M, a[sl] - b)
                Lm = Lw(m[:, :2], w0, w1)
                LR = Lw(M[:, :2, :].reshape(-1, 6), w0, w1).reshape(-1, 2, 3)
                # Heading of S's y axis (the sagittal rotation axis) in W; its rate marks
                # turns. (A window's unwrapped heading differs from the series' by a multiple
                # of 2 pi, which the rate does not see.)
                head = np.unwrap(np.arctan2(M[:, 1, 1], M[:, 0, 1]))
                w_rate = np.gradient(Lw(head, w0, w1, stride=False), t_s[sl])
                w = 1.0 / (1.0 + (w_rate / self.turn_rate_scale_rad_s) ** 2)
                w = w * valid[sl] * edge_w[sl]
                w_sum += float(w[c0 - w0 : c1 - w0].sum())
                # This block's decimated rows.
                d0 = -(-c0 // step) * step
                rows = np.arange(d0, c1, step)
                loc = rows - w0
                ws = w[loc]
                LRx = LR[loc, 0, :] if est_b else np.zeros((ws.size, 3))
                LRy = LR[loc, 1, :] if est_b else np.zeros((ws.size, 3))
                yx, yy = Lm[loc, 0], Lm[loc, 1]
                # Normal equations of the weighted system (rows x: [0, g L(B), L(R_c)_x]
                # for theta_y and b; rows y: [-g L(B), 0, L(R_c)_y]), from the sparse L(B)
                # without the tall (2 N/10, 2K+3) matrices. Small rotation d about x, y of
                # the corrected frame: L[m]_xy changes by g (-d_y, d_x) ... so the residual
                # L[m] = g (d_y, -d_x) + L[R_c]_xy db.
                Bb = B_rows[d0 // step : d0 // step + rows.size]
                BtWB = BtWB + Bb.T @ Bb.multiply(ws[:, None])
                Cx += -g * (Bb.T @ (ws[:, None] * LRy))
                Cy += g * (Bb.T @ (ws[:, None] * LRx))
                Gbb += LRx.T @ (ws[:, None] * LRx) + LRy.T @ (ws[:, None] * LRy)
                rhs[:nk] += -g * (Bb.T @ (ws * yy))
                rhs[nk : 2 * nk] += g * (Bb.T @ (ws * yx))
                rhs[2 * nk :] += LRx.T @ (ws * yx) + LRy.T @ (ws * yy)
                if last:  # kept for the residuals after the last step (the uncertainty)
                    blocks.append((Bb, LRx, LRy, yx, yy, ws))
            # Weights of mean 1: the balance between data and the priors does not depend on
            # how much of the walk turns.
            w_mean = w_sum / n
            Gtt = (g * g / w_mean) * BtWB
            C = np.vstack([Cx, Cy]) / w_mean
            G = sparse.bmat(
                [[sparse.block_diag([Gtt, Gtt]), sparse.csr_matrix(C)],
                 [sparse.csr_matrix(C.T), sparse.csr_matrix(Gbb / w_mean)]],
                format="csc",
            ) + RtR  # fmt: skip
            rhs /= w_mean
            # Regularise the total (theta + step, b + step), not the step.
            x0 = np.concatenate([theta[:, 0], theta[:, 1], b])
            rhs -= RtR @ x0
            sol = _solve_normal(G, rhs)
            theta += np.column_stack([sol[:nk], sol[nk : 2 * nk]])
            if est_b:
                b += sol[2 * nk :]
        self._evidence = self._uncertainty(G, sol, blocks, nk, est_b, t_s[-1] - t_s[0], w_mean)
        return knots, theta, b

    def _uncertainty(self, G, sol, blocks, nk, est_b, span_s, w_mean):
        """Per-axis standard deviation of the fitted tilt, radians: (data, confound).

        ``data``: the weighted RMS of the fit's residuals (the low-passed world horizontal
        specific force the tilt and bias do not explain: dynamic accelerations the stride
        average left, starts and stops, turns), as a tilt (/ g), over the square root of the
        number of independent low-pass windows (one per ``2.5 lowpass_sigma_s``).
        ``confound``: an accelerometer bias of ``accel_bias_sd_m_s2`` per axis looks like a
        tilt of ``b / g`` wherever the walk cannot tell them apart; the share of that prior
        variance the walk leaves (the least observable direction of the bias block of the
        normal equations' inverse, relative to its prior; ~1 on a straight walk, less with
        turns) scales it. With a known bias (``accel_bias_m_s2``) there is no confound.
        """
        g = GRAVITY_M_S2
        d_ty, d_tx, db = sol[nk : 2 * nk], sol[:nk], sol[2 * nk :]
        ss = wsum = 0.0
        for Bb, LRx, LRy, yx, yy, ws in blocks:
            ex = yx - (g * (Bb @ d_ty) + (LRx @ db if est_b else 0.0))
            ey = yy - (-g * (Bb @ d_tx) + (LRy @ db if est_b else 0.0))
            ss += float(np.sum(ws * (ex * ex + ey * ey)))
            wsum += 2.0 * float(ws.sum())
        rms = np.sqrt(ss / wsum) if wsum > 0 else 0.0
        self._residual_rms = float(rms)
        n_eff = max(1.0, span_s / (2.5 * self.lowpass_sigma_s))
        data = rms / g / np.sqrt(n_eff)
        if self.accel_bias_m_s2 is not None:
            return float(data), 0.0
        share = 1.0
        if est_b:
            Gd = G.toarray()
            try:
                Gi_bb = np.linalg.inv(Gd)[2 * nk :, 2 * nk :]
                share = float(np.clip(np.max(np.linalg.eigvalsh(Gi_bb)) * self.accel_bias_prior**2, 0, 1))
            except np.linalg.LinAlgError:
                share = 1.0
        return float(data), float(np.sqrt(share) * self.accel_bias_sd_m_s2 / g)

    def _rest_tilt(self, t_s, q, a, rest):
        """One constant tilt from the rest samples (stops) of a short series: knots (2,),
        tilt (2, 2) rad, bias (3,) (zeros: not observable here). Its uncertainty (for
        :meth:`_decide`): the spread of the stops' own tilts over sqrt(stops) (or of the rest
        samples over sqrt(their 0.1 s blocks) with one stop), and the accelerometer-bias
        confound in full (the shank stands alike at every stop)."""
        g = GRAVITY_M_S2
        idx = np.flatnonzero(rest)
        f = Rotation.from_quat(q[idx]).apply(a[idx])
        th = np.column_stack([-f[:, 1], f[:, 0]]) / g  # theta_x, theta_y per rest sample
        run = np.concatenate([[0], np.cumsum(np.diff(idx) > 1)])
        n_runs = int(run[-1]) + 1
        if n_runs >= 2:
            per = np.array([th[run == k].mean(axis=0) for k in range(n_runs)])
            data = float(np.sqrt(np.mean(np.var(per, axis=0, ddof=1))) / np.sqrt(n_runs))
        else:
            n_eff = max(1.0, idx.size / 10.0)
            data = float(np.sqrt(np.mean(np.var(th, axis=0))) / np.sqrt(n_eff))
        conf = 0.0 if self.accel_bias_m_s2 is not None else self.accel_bias_sd_m_s2 / g
        self._evidence = (data, float(conf))
        self._residual_rms = data * g
        mean = th.mean(axis=0)
        return np.array([t_s[0], t_s[-1]]), np.vstack([mean, mean]), np.zeros(3)

    def _decide(self, th: np.ndarray) -> dict:
        """Whether the fitted tilt ``th`` (K, 2) rad is supported by the fit's evidence
        (``self._evidence`` of the same :meth:`_solve`), and the numbers behind it."""
        data_sd, conf_sd = self._evidence
        # The walk's mean tilt and its standard error: the knots' spread about it (speed
        # changes and what the stride average leaves move the knots; knots 5 s apart with a
        # 2 s low-pass are nearly independent) over sqrt(knots), the residuals' share and
        # the accelerometer-bias confound, per axis.
        mean = th.mean(axis=0)
        spread = float(np.sqrt(np.mean(np.sum((th - mean) ** 2, axis=1)) / 2.0))
        se = spread / np.sqrt(th.shape[0]) if th.shape[0] > 2 else 0.0
        sd = float(np.sqrt(se**2 + data_sd**2 + conf_sd**2))
        resid = self._residual_rms / GRAVITY_M_S2
        # Under no tilt the mean's 2-D estimate is ~ Rayleigh(sd): |mean| > 2.5 sd happens
        # 4.4 % of the time. Or a varying tilt: the knots' spread about the mean above
        # ``variation_significance`` times what one knot's equations leave unexplained (the
        # residuals' rms as a tilt). On 60 s walks (grid and population, tools/
        # eval_tilt_bias.py) the spread was 1.4-2.4x the residual without an inclination
        # bias and 3-11x with one. Neither: the data do not support a tilt and nothing is
        # applied (not even the knots' variation, which without a tilt is mostly the walk's
        # changes of speed).
        vary = th.shape[0] > 2 and spread > self.variation_significance * resid
        applied = bool(
            self.apply == "always" or np.linalg.norm(mean) > self.significance * sd or vary
        )
        return {
            "applied": applied,
            "mean_deg": np.degrees(mean),
            "estimate_deg": float(np.degrees(np.linalg.norm(mean))),
            "sd_deg": float(np.degrees(sd)),
            "sd_data_deg": float(np.degrees(np.hypot(se, data_sd))),
            "sd_accel_bias_deg": float(np.degrees(conf_sd)),
            "spread_deg": float(np.degrees(spread)),
            "residual_deg": float(np.degrees(resid)),
        }

    def fit(self, stamp_ns, quat_xyzw, accel_m_s2, gyro_rad_s=None) -> TiltBiasCorrector:
        """Estimate the tilt bias from a whole IMU series.

        Parameters
        ----------
        stamp_ns : ndarray, shape (N,), int64
            IMU stamps, nanoseconds (any order; non-finite rows and repeated stamps dropped).
        quat_xyzw : ndarray, shape (N, 4)
            Measured orientation ``R_WS`` (S into W, ENU), (x, y, z, w).
        accel_m_s2 : ndarray, shape (N, 3)
            Specific force in S, m/s^2 (+g up at rest).
        gyro_rad_s : ndarray, shape (N, 3), optional
            Angular velocity in S, same rows. Used on a short series with stops (< 4 knot
            intervals, >= 1 s at rest): the tilt is then read at the stops off the
            gyro-smoothed orientation (:func:`vdga.geometry.smooth_if_consistent`, the gyro's
            bias from the stops), which is the fused orientation's tilt averaged over the
            walk, i.e. what remains after the same smoothing of the corrected orientation
            (the smoother commutes with a constant rotation). Without it the raw
            orientation at the stops is used (its tilt at those instants only).

        Returns
        -------
        self
        """
        self._check_settings()
        if gyro_rad_s is not None:
            g_in = np.asarray(gyro_rad_s, dtype=np.float64)
            a_in = np.asarray(accel_m_s2, dtype=np.float64)
            if g_in.shape != a_in.shape:
                raise InputError(f"need gyro rates of the accelerations' shape {a_in.shape}, got {g_in.shape}")
            t, q, ag = self._clean(stamp_ns, quat_xyzw, np.concatenate([a_in, g_in], axis=1))
            a, gyro = ag[:, :3], ag[:, 3:]
        else:
            t, q, a = self._clean(stamp_ns, quat_xyzw, accel_m_s2)
            gyro = None
        if t.size < 10:
            raise InputError(f"need at least 10 finite IMU samples, got {t.size}")
        t_s = (t - t[0]) / NS_PER_S
        if t_s[-1] < self.min_duration_s:
            raise InputError(
                f"IMU series too short: {t_s[-1]:.2f} s < min_duration_s = {self.min_duration_s} s"
            )
        fs = 1.0 / float(np.median(np.diff(t_s)))
        known = self._known_bias()
        if known is not None:
            a = a - known
        rest = None
        if not self.causal and t_s[-1] < _MIN_VARYING_INTERVALS * self.knot_spacing_s:
            from vdga.geometry._smooth import _MIN_REST_S, rest_mask

            rest = rest_mask(a, fs)
            if rest.sum() < _MIN_REST_S * fs:
                rest = None
        if rest is not None:
            # A short walk with stops: at rest the accelerometer reads gravity itself, so the
            # tilt is the horizontal part of R_WS_meas a_S there (plus the accelerometer's
            # bias), free of the walk's accelerations; the stride-averaged fit is disturbed
            # by each stop's deceleration and restart (~1 m/s^2 inside its low-pass).
            q_ref = q
            if gyro is not None and np.all(np.isfinite(gyro)):
                from vdga.geometry._smooth import smooth_if_consistent

                q_s, _ = smooth_if_consistent(t, q, gyro, accel_m_s2=a)
                if q_s is not None and np.all(np.isfinite(q_s)):
                    q_ref = q_s
            knots, theta, b = self._rest_tilt(t_s, q_ref, a, rest)
        if not self.causal:
            if rest is None:
                knots, theta, b = self._solve(t_s, q, a, fs, np.zeros(3))
            self.knot_ns_ = t[0] + np.round(knots * NS_PER_S).astype(np.int64)
            self.tilt_rad_ = theta
        else:
            ups = np.arange(min(self.min_duration_s, t_s[-1]), t_s[-1] + 1e-9, self.update_s)
            thetas, fits, applied = [], [], []
            b = np.zeros(3)
            for u in ups:
                sel = (t_s > u - self.history_s) & (t_s <= u)
                knots, theta, b = self._solve(t_s[sel], q[sel], a[sel], fs, b)
                at = max(u - self.causal_lag_s, t_s[sel][0])
                held = [np.interp(at, knots, theta[:, k]) for k in range(2)]
                d = self._decide(theta)
                fits.append(held)
                applied.append(d["applied"])
                thetas.append(held if d["applied"] else [0.0, 0.0])
            # Before the first update: the first estimate (from the first seconds) holds.
            self.knot_ns_ = t[0] + np.round(ups * NS_PER_S).astype(np.int64)
            self.tilt_rad_ = np.asarray(thetas)
            self._causal_fit, self._causal_applied, self._causal_decision = (
                np.asarray(fits), applied, d
            )
        self.accel_bias_m_s2_ = b if known is None else known + b
        if not self.causal:
            d = self._decide(self.tilt_rad_)
            self.tilt_fit_rad_ = self.tilt_rad_
            if not d["applied"]:
                self.tilt_rad_ = np.zeros_like(self.tilt_fit_rad_)
        else:
            # Decided window by window (on what each update saw): the last window's numbers.
            d = self._causal_decision
            d["applied"] = bool(np.any(self._causal_applied))
            self.tilt_fit_rad_ = self._causal_fit
        self.applied_ = d["applied"]
        self.tilt_mean_deg_ = d["mean_deg"]
        self.tilt_estimate_deg_ = d["estimate_deg"]
        self.tilt_sd_deg_ = d["sd_deg"]
        self.tilt_sd_data_deg_ = d["sd_data_deg"]
        self.tilt_sd_accel_bias_deg_ = d["sd_accel_bias_deg"]
        self.tilt_spread_deg_ = d["spread_deg"]
        self.residual_deg_ = d["residual_deg"]
        self.tilt_rms_deg_ = float(np.degrees(np.sqrt(np.mean(np.sum(self.tilt_rad_**2, axis=1)))))
        self.n_samples_ = int(t.size)
        return self

    def tilt_at(self, query_ns) -> np.ndarray:
        """Tilt ``R_delta`` at query stamps as a rotation vector about world x, y.

        Parameters
        ----------
        query_ns : ndarray, shape (Q,), int64
            Stamps (IMU clock), nanoseconds; clamped to the fitted range.

        Returns
        -------
        ndarray, shape (Q, 2)
            Radians.
        """
        check_is_fitted(self, "tilt_rad_")
        qn = np.atleast_1d(np.asarray(query_ns))
        if qn.dtype.kind not in "iu":
            raise InputError(f"query stamps must be integer nanoseconds, got dtype {qn.dtype}")
        rel = (qn.astype(np.int64) - self.knot_ns_[0]).astype(np.float64)
        kn = (self.knot_ns_ - self.knot_ns_[0]).astype(np.float64)
        if self.causal:
            # Zero-order hold: an instant only sees updates at or before it.
            j = np.clip(np.searchsorted(kn, rel, side="right") - 1, 0, kn.size - 1)
            return self.tilt_rad_[j]
        return np.column_stack([np.interp(rel, kn, self.tilt_rad_[:, k]) for k in range(2)])

    def correct(self, stamp_ns, quat_xyzw) -> np.ndarray:
        """Remove the fitted tilt: ``R_WS_corr = R_delta(t)^-1 R_WS_meas``.

        Parameters
        ----------
        stamp_ns : ndarray, shape (N,), int64
            Stamps of the orientations (IMU clock), nanoseconds.
        quat_xyzw : ndarray, shape (N, 4)
            Measured ``R_WS``, (x, y, z, w).

        Returns
        -------
        ndarray, shape (N, 4)
            Corrected ``R_WS`` (x, y, z, w), same order as the input.
        """
        check_is_fitted(self, "tilt_rad_")
        t = np.asarray(stamp_ns)
        q = np.asarray(quat_xyzw, dtype=np.float64)
        if t.ndim != 1 or q.shape != (t.size, 4):
            raise InputError(
                f"need stamps (N,) and quaternions (N, 4), got {t.shape} and {q.shape}"
            )
        if not np.all(np.isfinite(q)) or np.any(np.linalg.norm(q, axis=1) < 1e-9):
            raise InputError("quaternions must be finite and nonzero")
        R_d = _tilt_rotation(self.tilt_at(t))
        return (R_d.inv() * Rotation.from_quat(q)).as_quat()
