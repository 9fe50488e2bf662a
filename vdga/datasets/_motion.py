"""Human-motion sources: reklab ankle perturbations, gatk treadmill gait, ipol foot IMUs."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from vdga.datasets._common import (
    DatasetError,
    check_finite,
    check_shape,
    loadmat,
    loadtxt,
    need_file,
    source_dir,
)

__all__ = [
    "IPOL_TRIALS",
    "REKLAB_RECORDS",
    "AnkleRecord",
    "GatkGait",
    "IpolTrial",
    "load_gatk_gait",
    "load_ipol_gait",
    "load_reklab_ankle",
]

REKLAB_RECORDS = ("z_pf", "z_pf2", "z_df", "z_df2", "z_df3")
IPOL_TRIALS = (
    "1-1 1-2 2-1 3-1 3-2 4-1 4-2 5-1 6-1 7-1 7-2 8-1 9-1 10-1 11-1 12-1 12-2 13-1 13-2 14-1"
).split()
_NS = 1_000_000_000


@dataclass(frozen=True)
class AnkleRecord:
    """One reklab position-perturbation record.

    Attributes
    ----------
    name : str
    time_s : ndarray, shape (N,)
    position_rad : ndarray, shape (N,)
        Ankle angle, rad (offset and sign undocumented).
    torque_nm : ndarray, shape (N,)
        Ankle torque, N m (anti-correlated with the angle).
    rate_hz : float
        1000.
    """

    name: str
    time_s: np.ndarray
    position_rad: np.ndarray
    torque_nm: np.ndarray
    rate_hz: float


def load_reklab_ankle(record: str, root: str | Path | None = None) -> AnkleRecord:
    """One record (``z_pf``, ``z_pf2``, ``z_df``, ``z_df2``, ``z_df3``) from its ``.npz``
    (arrays ``t``, ``position_rad``, ``torque_nm``; read without pickle).

    Raises
    ------
    DatasetError
        An unknown record, a missing file or array, arrays of unequal length, non-finite
        values, or time stamps not evenly spaced.
    """
    folder = source_dir("reklab_ankle", root)
    if record not in REKLAB_RECORDS:
        raise DatasetError(folder / record, f"unknown record; expected one of {REKLAB_RECORDS}")
    path = need_file(folder, f"{record}.npz")
    try:
        with np.load(path, allow_pickle=False) as d:
            t, q, tq = (
                np.asarray(d[k], dtype=np.float64) for k in ("t", "position_rad", "torque_nm")
            )
    except (ValueError, KeyError, OSError) as exc:
        raise DatasetError(path, f"expected arrays t, position_rad, torque_nm ({exc})") from None
    for what, a in (("t", t), ("position_rad", q), ("torque_nm", tq)):
        check_shape(path, what, a, (t.size,))
        check_finite(path, what, a)
    dt = np.diff(t)
    if t.size < 2 or np.ptp(dt) > 1e-6 * np.median(dt) + 1e-12 or np.median(dt) <= 0:
        raise DatasetError(path, "t must be evenly spaced and increasing")
    return AnkleRecord(record, t, q, tq, float(1.0 / np.median(dt)))


#: rawdata.txt's columns after TimeStamp (README "Layout and columns").
GATK_COLUMNS = (
    "RSHO.PosX RSHO.PosY RGTRO.PosX RGTRO.PosY RLEK.PosX RLEK.PosY RLM.PosX RLM.PosY "
    "RHEE.PosX RHEE.PosY RMT5.PosX RMT5.PosY FP2.ForX FP2.ForY FP2.MomZ"
).split()


@dataclass(frozen=True)
class GatkGait:
    """gatk treadmill walking: sagittal markers + force plate with the toolkit's reference
    inverse dynamics, and the separate 55 s vertical GRF.

    Attributes
    ----------
    time_s : ndarray, shape (N,)
        rawdata.txt time, 100 Hz (7.00 ... 10.00 s).
    raw : dict of str -> ndarray (N,)
        rawdata.txt columns by name (markers m, X forward Y up; FP2 forces N, moment N m);
        NaN where a marker is missing.
    reference : ndarray, shape (N, 15)
        ``refresults``: angles hip/knee/ankle (rad), rates (rad/s), moments (N m/kg), joint
        forces (N/kg); plantarflexion positive.
    body_mass_kg : float
        67.2 (``test.m``).
    grf_time_s : ndarray, shape (M,)
        Time of the vertical GRF, ~100 Hz, not perfectly regular.
    grf_vertical_n : ndarray, shape (M,)
        Vertical ground reaction force of one foot, N.
    """

    time_s: np.ndarray
    raw: dict = field(repr=False)
    reference: np.ndarray = field(repr=False)
    body_mass_kg: float = 67.2
    grf_time_s: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    grf_vertical_n: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    @property
    def ankle_angle_rad(self) -> np.ndarray:
        return self.reference[:, 2]

    @property
    def ankle_moment_nm_per_kg(self) -> np.ndarray:
        return self.reference[:, 8]

    @property
    def stance(self) -> np.ndarray:
        """Rows (N,) with the right foot on the plate (FP2 Fy > 20 N, the README's reading)."""
        return self.raw["FP2.ForY"] > 20.0

    @property
    def grf_stamp_ns(self) -> np.ndarray:
        return np.rint(self.grf_time_s * _NS).astype(np.int64)


def load_gatk_gait(root: str | Path | None = None) -> GatkGait:
    """``rawdata.txt`` (301 x 16), ``refresults.mat`` (301 x 15) and
    ``example_vertical_grf.csv`` (time, N).

    Raises
    ------
    DatasetError
        A missing file, tables of the wrong width or length, a reference with NaN, GRF time
        not increasing.
    """
    folder = source_dir("gatk_gait", root)
    raw_path = need_file(folder, "rawdata.txt")
    raw = check_shape(raw_path, "rawdata", loadtxt(raw_path, "rawdata", comments="%"), (None, 16))
    ref_path = need_file(folder, "refresults.mat")
    ref = np.asarray(loadmat(ref_path, "refresults")["refresults"], dtype=np.float64)
    check_shape(ref_path, "refresults", ref, (raw.shape[0], 15))
    check_finite(ref_path, "refresults", ref)
    check_finite(raw_path, "TimeStamp", raw[:, 0])
    grf_path = need_file(folder, "example_vertical_grf.csv")
    grf = check_shape(grf_path, "GRF", loadtxt(grf_path, "GRF", delimiter=","), (None, 2))
    check_finite(grf_path, "GRF", grf)
    if np.any(np.diff(grf[:, 0]) <= 0):
        raise DatasetError(grf_path, "time (column 1) must increase")
    cols = {name: raw[:, i + 1] for i, name in enumerate(GATK_COLUMNS)}
    return GatkGait(raw[:, 0], cols, ref, 67.2, grf[:, 0], grf[:, 1])


@dataclass(frozen=True)
class IpolTrial:
    """One ipol trial, one foot's IMU (Xsens MTw Awinda, 100 Hz) with hand-checked events.

    Time is the Xsens packet counter's: ``(PacketCounter - first) * 10 ms`` (lost packets
    leave gaps; the event indices count packets, README "Ground truth").

    Attributes
    ----------
    code : str
        ``<subject>-<trial>``.
    foot : str
        ``"left"`` or ``"right"``.
    stamp_ns : ndarray, shape (N,), int64
        Packet time, nanoseconds from the first packet.
    accel_m_s2 : ndarray, shape (N, 3)
        Specific force (gravity included), sensor axes, m/s^2.
    gyro_rad_s : ndarray, shape (N, 3)
        Angular velocity, sensor axes, rad/s.
    mag : ndarray, shape (N, 3)
        Magnetic field, normalised units.
    heel_strike_ns, toe_off_ns : ndarray, shape (S,), int64
        The hand-checked events of this foot: each step is [toe-off, heel-strike].
    trial_ns, uturn_ns : tuple of 2 int
        ``TrialBoundaries`` and ``UTurnBoundaries`` as times.
    meta : dict
        The trial's JSON (subject, age, height, ...).
    n_duplicates : int
        Rows dropped because they repeat the previous packet's counter.
    """

    code: str
    foot: str
    stamp_ns: np.ndarray
    accel_m_s2: np.ndarray
    gyro_rad_s: np.ndarray
    mag: np.ndarray
    heel_strike_ns: np.ndarray
    toe_off_ns: np.ndarray
    trial_ns: tuple[int, int]
    uturn_ns: tuple[int, int]
    meta: dict = field(repr=False)
    n_duplicates: int = 0

    @property
    def rate_hz(self) -> float:
        return 100.0

    @property
    def n_lost(self) -> int:
        """Packets missing between the first and the last row."""
        return int((self.stamp_ns[-1] - self.stamp_ns[0]) // 10_000_000 + 1 - self.stamp_ns.size)

    def walking(self) -> np.ndarray:
        """Rows (N,) inside ``TrialBoundaries``."""
        return (self.stamp_ns >= self.trial_ns[0]) & (self.stamp_ns < self.trial_ns[1])


def load_ipol_gait(code: str, foot: str = "right", root: str | Path | None = None) -> IpolTrial:
    """One trial's foot IMU (``GaitData/<code>_rf.txt`` or ``_lf.txt``) and events
    (``GaitData/<code>.json``).

    Raises
    ------
    DatasetError
        An unknown trial or foot, a file whose first line is not ``Acquisition frequency:
        100 Hz`` or whose header is not the Xsens columns, packet counters that go back, a
        JSON without the event lists, events outside the recording.
    """
    folder = source_dir("ipol_gait", root) / "GaitData"
    if code not in IPOL_TRIALS:
        raise DatasetError(folder / code, f"unknown trial; this subset has {' '.join(IPOL_TRIALS)}")
    if foot not in ("left", "right"):
        raise DatasetError(folder / code, f"foot must be 'left' or 'right', got {foot!r}")
    path = need_file(folder, f"{code}_{foot[0]}f.txt")
    with path.open() as f:
        first, header = f.readline().strip(), f.readline().split()
    if first != "Acquisition frequency: 100 Hz":
        raise DatasetError(path, f"line 1: expected 'Acquisition frequency: 100 Hz', got {first!r}")
    want = "PacketCounter Acc_X Acc_Y Acc_Z Gyr_X Gyr_Y Gyr_Z Mag_X Mag_Y Mag_Z".split()
    if header != want:
        raise DatasetError(path, f"line 2: expected the columns {' '.join(want)}")
    a = check_shape(path, "table", loadtxt(path, "table", skiprows=2), (None, 10))
    check_finite(path, "table", a)
    pc = a[:, 0].astype(np.int64)
    step = np.diff(pc)
    # Xsens' packet counter is 16-bit: a wrap shows as a drop of ~65536.
    step = np.where(step < -60000, step + 65536, step)
    if np.any(step < 0):
        raise DatasetError(path, f"PacketCounter goes back at line {int(np.argmax(step < 0)) + 4}")
    # A packet logged twice (trial 11-1 has some): keep its first row.
    keep = np.concatenate([[True], step > 0])
    packets = np.concatenate([[0], np.cumsum(step)])[keep]
    a = a[keep]
    meta_path = need_file(folder, f"{code}.json")
    try:
        meta = json.loads(meta_path.read_text())
        steps = np.asarray(meta["LeftFootEvents" if foot == "left" else "RightFootEvents"], int)
        bounds = [int(x) for x in meta["TrialBoundaries"]]
        uturn = [int(x) for x in meta["UTurnBoundaries"]]
    except (ValueError, KeyError, TypeError) as exc:
        raise DatasetError(meta_path, f"expected the events and boundaries ({exc!r})") from None
    check_shape(meta_path, "foot events", steps, (None, 2))
    if steps.size and (
        steps.min() < 0 or steps.max() > packets[-1] or np.any(steps[:, 1] <= steps[:, 0])
    ):
        raise DatasetError(
            meta_path, "foot events must be [toe-off, heel-strike] inside the recording"
        )
    ns = 10_000_000
    return IpolTrial(
        code=code, foot=foot, stamp_ns=packets * ns, accel_m_s2=a[:, 1:4], gyro_rad_s=a[:, 4:7],
        mag=a[:, 7:10], heel_strike_ns=steps[:, 1] * ns, toe_off_ns=steps[:, 0] * ns,
        trial_ns=(bounds[0] * ns, bounds[1] * ns), uturn_ns=(uturn[0] * ns, uturn[1] * ns),
        meta=meta, n_duplicates=int((~keep).sum()),
    )  # fmt: skip
