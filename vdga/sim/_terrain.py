"""Terrain presets as triangle meshes, the walking path, and support queries.

A terrain is one triangle soup in the world frame W (ENU, z up) with, per triangle, an
infrared albedo and the index of the planar ground piece it belongs to (-1 for walls, boxes:
things that are not ground). ``level``, ``ramp`` and ``stairs`` are height profiles along x
(walked straight along +x); ``clutter`` adds boxes beside the walking line; ``hallway`` is the
dissertation's loop with walls, walked clockwise then counter-clockwise.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vdga.sim._config import TerrainConfig, WalkConfig

__all__ = ["MeshPart", "Terrain", "WalkPath", "box_mesh", "make_terrain"]


@dataclass(frozen=True)
class MeshPart:
    """A triangle mesh with per-triangle attributes.

    Attributes
    ----------
    vertices : ndarray, shape (V, 3), float32
        Vertex positions, metres, in the part's frame.
    triangles : ndarray, shape (T, 3), int32
        Vertex indices (counter-clockwise seen from outside).
    albedo : ndarray, shape (T,), float32
        Infrared reflectance 0-1.
    plane_id : ndarray, shape (T,), int32
        Index into the terrain's ``planes`` of the ground piece, or -1.
    """

    vertices: np.ndarray
    triangles: np.ndarray
    albedo: np.ndarray
    plane_id: np.ndarray

    @staticmethod
    def concat(parts: list[MeshPart]) -> MeshPart:
        verts, tris, alb, pid = [], [], [], []
        off = 0
        for p in parts:
            verts.append(p.vertices)
            tris.append(p.triangles + off)
            alb.append(p.albedo)
            pid.append(p.plane_id)
            off += len(p.vertices)
        return MeshPart(
            np.concatenate(verts).astype(np.float32),
            np.concatenate(tris).astype(np.int32),
            np.concatenate(alb).astype(np.float32),
            np.concatenate(pid).astype(np.int32),
        )


def _quad(p0, p1, p2, p3, albedo: float, plane_id: int) -> MeshPart:
    """Quad p0-p1-p2-p3 (counter-clockwise seen from the side its normal points to)."""
    v = np.array([p0, p1, p2, p3], dtype=np.float32)
    t = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int32)
    return MeshPart(v, t, np.full(2, albedo, np.float32), np.full(2, plane_id, np.int32))


def box_mesh(
    size_m, T_world_box: np.ndarray | None = None, albedo: float = 0.5, origin_m=(0.0, 0.0, 0.0)
) -> MeshPart:
    """A box (Open3D ``create_box``) of size (x, y, z) with its min corner at ``origin_m``,
    then transformed by ``T_world_box`` (4, 4)."""
    import open3d as o3d

    m = o3d.geometry.TriangleMesh.create_box(*[float(s) for s in size_m])
    v = np.asarray(m.vertices) + np.asarray(origin_m, dtype=float)
    if T_world_box is not None:
        v = v @ T_world_box[:3, :3].T + T_world_box[:3, 3]
    t = np.asarray(m.triangles, dtype=np.int32)
    return MeshPart(
        v.astype(np.float32), t, np.full(len(t), albedo, np.float32), np.full(len(t), -1, np.int32)
    )


class WalkPath:
    """A planar walking line: a polyline with rounded corners, sampled every ``step_m``.

    ``evaluate(s)`` gives the point (x, y) and heading (rad, unwrapped, from +x) at arc length s.
    """

    def __init__(self, points_xy: np.ndarray, radius_m: float, step_m: float = 0.01) -> None:
        P = np.asarray(points_xy, dtype=float)
        pieces = [P[:1]]
        for i in range(1, len(P) - 1):
            a, b, c = P[i - 1], P[i], P[i + 1]
            u1 = (b - a) / np.linalg.norm(b - a)
            u2 = (c - b) / np.linalg.norm(c - b)
            turn = np.arctan2(u1[0] * u2[1] - u1[1] * u2[0], u1 @ u2)
            if abs(turn) < 1e-6:
                pieces.append(b[None])
                continue
            # Fillet radius shrinks where the neighbouring segments are too short for it.
            room = 0.5 * min(np.linalg.norm(b - a), np.linalg.norm(c - b))
            r = min(radius_m, room / np.tan(abs(turn) / 2.0))
            d = r * np.tan(abs(turn) / 2.0)
            start = b - u1 * d
            left = np.array([-u1[1], u1[0]])
            centre = start + np.sign(turn) * r * left
            a0 = np.arctan2(*(start - centre)[::-1])
            ang = a0 + np.linspace(0.0, turn, max(int(abs(turn) * r / step_m), 2))
            pieces.append(centre + r * np.stack([np.cos(ang), np.sin(ang)], axis=1))
        pieces.append(P[-1:])
        Q = np.concatenate(pieces)
        # Resample uniformly in arc length.
        seg = np.linalg.norm(np.diff(Q, axis=0), axis=1)
        keep = np.concatenate([[True], seg > 1e-9])
        Q = Q[keep]
        s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(Q, axis=0), axis=1))])
        self.length_m = float(s[-1])
        self.s = np.arange(0.0, self.length_m + step_m, step_m)
        self.xy = np.stack([np.interp(self.s, s, Q[:, 0]), np.interp(self.s, s, Q[:, 1])], axis=1)
        d = np.gradient(self.xy, self.s, axis=0)
        self.heading = np.unwrap(np.arctan2(d[:, 1], d[:, 0]))

    def evaluate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Point (N, 2) and heading (N,) at arc lengths s (N,), extrapolating straight."""
        s = np.asarray(s, dtype=float)
        sc = np.clip(s, 0.0, self.length_m)
        xy = np.stack(
            [np.interp(sc, self.s, self.xy[:, 0]), np.interp(sc, self.s, self.xy[:, 1])], axis=-1
        )
        h = np.interp(sc, self.s, self.heading)
        extra = (s - sc)[..., None]
        xy = xy + extra * np.stack([np.cos(h), np.sin(h)], axis=-1)
        return xy, h


@dataclass
class Terrain:
    """A terrain: mesh, ground planes, walking path and footfall rules.

    Attributes
    ----------
    name : str
        Preset name.
    mesh : MeshPart
        All triangles in W.
    planes : ndarray, shape (P, 4)
        Ground pieces [a, b, c, d] in W, (a, b, c) the unit up normal: a x + b y + c z + d = 0.
    path : WalkPath
        The walking line (arc length from the start).
    course_length_m : float or None
        Length of the preset's course (hallway: both laps), None for open-ended walks.
    profile : ndarray or None, shape (K, 2)
        Height profile (x, z) for profile terrains (ramp, stairs, level), else None (flat z = 0).
    """

    name: str
    mesh: MeshPart
    planes: np.ndarray
    path: WalkPath
    course_length_m: float | None = None
    profile: np.ndarray | None = None
    tread_m: float = 0.0

    # -- support -----------------------------------------------------------------------------
    def support(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ground under points (N, 2): height (N,), plane index (N,), slope along +x (N,, rad)."""
        xy = np.atleast_2d(np.asarray(xy, dtype=float))
        n = len(xy)
        if self.profile is None:
            return np.zeros(n), np.zeros(n, dtype=int), np.zeros(n)
        P = self.profile
        dx = np.diff(P[:, 0])
        walk = np.flatnonzero(dx > 1e-9)  # non-vertical segments, each its own plane
        x0, x1 = P[walk, 0], P[walk + 1, 0]
        z0, z1 = P[walk, 1], P[walk + 1, 1]
        j = np.clip(np.searchsorted(x1, xy[:, 0], side="left"), 0, len(walk) - 1)
        slope = (z1[j] - z0[j]) / (x1[j] - x0[j])
        z = z0[j] + slope * (xy[:, 0] - x0[j])
        return z, j, np.arctan(slope)

    def footfall_intervals(self, foot_back_m: float, foot_front_m: float) -> np.ndarray | None:
        """Heel positions x where the whole sole lies on one ground piece: (K, 3) rows
        [x_min, x_max, is_step]; None when every position is fine (flat terrains)."""
        if self.profile is None:
            return None
        P = self.profile
        rows = []
        for i in np.flatnonzero(np.diff(P[:, 0]) > 1e-9):
            a, b = P[i, 0] + foot_back_m + 0.01, P[i + 1, 0] - foot_front_m - 0.01
            if a <= b:
                is_step = float(self.tread_m > 0 and P[i + 1, 0] - P[i, 0] < 1.0)
                rows.append((a, b, is_step))
        return np.array(rows)


def _profile_mesh(
    profile: np.ndarray, half_width: float, albedo: float
) -> tuple[list[MeshPart], np.ndarray]:
    parts, planes = [], []
    pid = 0
    for i in range(len(profile) - 1):
        (xa, za), (xb, zb) = profile[i], profile[i + 1]
        if np.hypot(xb - xa, zb - za) < 1e-9:
            continue
        vertical = abs(xb - xa) < 1e-9
        quad = _quad(
            (xa, -half_width, za),
            (xb, -half_width, zb),
            (xb, half_width, zb),
            (xa, half_width, za),
            albedo,
            -1 if vertical else pid,
        )
        parts.append(quad)
        if not vertical:
            n = np.array([-(zb - za), 0.0, xb - xa])
            n /= np.linalg.norm(n)
            planes.append([n[0], n[1], n[2], -(n[0] * xa + n[2] * za)])
            pid += 1
    return parts, np.array(planes)


def _ramp_profile(ts: TerrainConfig, slope_deg: float, length: float) -> np.ndarray:
    pts = [(-20.0, 0.0), (ts.lead_in_m, 0.0)]
    x, z = ts.lead_in_m, 0.0
    rise = ts.ramp_length_m * np.tan(np.radians(slope_deg))
    while x < length:
        for dz in (rise, -rise):
            x += ts.ramp_length_m
            z += dz
            pts.append((x, z))
            x += ts.flat_length_m
            pts.append((x, z))
    return np.array(pts)


def _stairs_profile(ts: TerrainConfig, length: float) -> np.ndarray:
    pts = [(-20.0, 0.0), (ts.lead_in_m, 0.0)]
    x, z = ts.lead_in_m, 0.0
    while x < length:
        for sign in (1, -1):
            for _ in range(ts.stair_steps):
                if sign > 0:
                    z += ts.stair_rise_m
                    pts.append((x, z))
                    x += ts.stair_tread_m
                    pts.append((x, z))
                else:
                    x += ts.stair_tread_m
                    pts.append((x, z))
                    z -= ts.stair_rise_m
                    pts.append((x, z))
            x += ts.landing_length_m if sign > 0 else ts.flat_length_m
            pts.append((x, z))
    return np.array(pts)


def _hallway_polygon(ts: TerrainConfig) -> np.ndarray:
    """The course: a rectilinear loop with 18 corners (11 convex, 7 concave), counter-clockwise.

    A rectangle with one corner cut and three edge notches: walked once each way this gives
    the dissertation's 18 right and 18 left turns; with the default sizes the perimeter is
    68.0 m (the dissertation: 225 ft = 68.6 m).
    """
    X, Y = ts.hallway_size_m
    w, d = ts.hallway_notch_m
    c = w  # corner cut size
    bx = 0.3 * X  # bottom notch start
    tx = 0.3 * X  # top notch start (walked towards -x)
    ly = 0.3 * Y  # left notch start (walked towards -y)
    return np.array([
        (0.0, 0.0), (bx, 0.0), (bx, d), (bx + w, d), (bx + w, 0.0),
        (X, 0.0), (X, Y - c), (X - c, Y - c), (X - c, Y),
        (tx + w, Y), (tx + w, Y - d), (tx, Y - d), (tx, Y),
        (0.0, Y), (0.0, ly + w), (d, ly + w), (d, ly), (0.0, ly),
    ])  # fmt: skip


def _offset_rectilinear(poly: np.ndarray, dist: float) -> np.ndarray:
    """Offset a closed counter-clockwise rectilinear polygon outwards by ``dist`` (< 0 inwards)."""
    n = len(poly)
    out = np.empty_like(poly)
    for i in range(n):
        a, b, c = poly[i - 1], poly[i], poly[(i + 1) % n]
        e1, e2 = (b - a) / np.linalg.norm(b - a), (c - b) / np.linalg.norm(c - b)
        n1, n2 = np.array([e1[1], -e1[0]]), np.array([e2[1], -e2[0]])  # outward normals (CCW)
        out[i] = b + dist * (n1 + n2)  # exact for right-angle corners
    return out


def _walls(poly: np.ndarray, height: float, albedo: float, inward: bool) -> list[MeshPart]:
    parts = []
    n = len(poly)
    for i in range(n):
        a, b = poly[i], poly[(i + 1) % n]
        if inward:  # normal towards the polygon's inside (the outer wall faces the walker)
            parts.append(_quad((*a, 0.0), (*a, height), (*b, height), (*b, 0.0), albedo, -1))
        else:
            parts.append(_quad((*a, 0.0), (*b, 0.0), (*b, height), (*a, height), albedo, -1))
    return parts


def _hallway_path(poly: np.ndarray, radius: float, laps: int) -> tuple[WalkPath, float]:
    """Clockwise lap, a U-turn, counter-clockwise lap, ... starting mid first edge."""
    start = 0.5 * (poly[0] + poly[1])
    cw = np.concatenate([[start], [poly[0]], poly[:0:-1], [start]])
    ccw = np.concatenate([[start], poly[1:], [poly[0]], [start]])
    h = (poly[0] - poly[1]) / np.linalg.norm(poly[0] - poly[1])  # clockwise heading on edge 0
    nin = np.array([-h[1], h[0]]) * -1.0  # the loop's inside is left of the CCW heading -h
    pts = [cw]
    direction = -1
    for _ in range(laps - 1):
        # U-turn inside the hallway: forward, across 0.6 m, back, then rejoin the line.
        hd = h if direction < 0 else -h
        uturn = np.array(
            [
                start + 1.5 * hd,
                start + 1.5 * hd + 0.6 * nin,
                start - 0.5 * hd + 0.6 * nin,
                start - 1.5 * hd,
            ]
        )
        pts.append(uturn)
        lap = ccw if direction < 0 else cw
        pts.append(lap[1:])
        direction = -direction
    P = np.concatenate(pts)
    keep = np.concatenate([[True], np.linalg.norm(np.diff(P, axis=0), axis=1) > 1e-9])
    path = WalkPath(P[keep], radius)
    return path, path.length_m


def make_terrain(config: WalkConfig, walk_length_m: float, rng: np.random.Generator) -> Terrain:
    """Build the preset of ``config.terrain`` long enough for ``walk_length_m`` of walking."""
    ts = config.terrain_sizes
    name = config.terrain_name
    length = walk_length_m + 30.0
    r = config.gait.turn_radius_m
    if name in ("level", "ramp", "stairs", "clutter"):
        if name == "ramp":
            profile = _ramp_profile(ts, config.ramp_deg, length)
        elif name == "stairs":
            profile = _stairs_profile(ts, length)
        else:
            profile = np.array([(-20.0, 0.0), (length + 20.0, 0.0)])
        parts, planes = _profile_mesh(profile, 12.0, ts.floor_albedo)
        if name == "clutter":
            n_box = int(ts.clutter_boxes_per_m * length)
            for _ in range(n_box):
                size = rng.uniform([0.08, 0.08, 0.04], [0.45, 0.45, 0.35])
                x = rng.uniform(1.0, length)
                y = rng.choice([-1.0, 1.0]) * rng.uniform(0.35, 1.6)
                yaw = rng.uniform(0, np.pi)
                T = np.eye(4)
                c, s = np.cos(yaw), np.sin(yaw)
                T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
                T[:3, 3] = (x, y, 0.0)
                parts.append(
                    box_mesh(
                        size,
                        T,
                        float(rng.uniform(0.2, 0.9)),
                        origin_m=(-size[0] / 2, -size[1] / 2, 0.0),
                    )
                )
        path = WalkPath(np.array([(0.0, 0.0), (length, 0.0)]), r)
        return Terrain(
            name,
            MeshPart.concat(parts),
            planes,
            path,
            None,
            None if name in ("level", "clutter") else profile,
            ts.stair_tread_m if name == "stairs" else 0.0,
        )
    # hallway
    poly = _hallway_polygon(ts)
    perimeter = float(np.sum(np.linalg.norm(np.diff(np.vstack([poly, poly[:1]]), axis=0), axis=1)))
    laps = max(2, int(np.ceil(walk_length_m / perimeter)) + 1)
    path, _ = _hallway_path(poly, r, laps)
    course = _hallway_path(poly, r, 2)[1]
    lo, hi = poly.min(axis=0) - 10.0, poly.max(axis=0) + 10.0
    floor = _quad(
        (lo[0], lo[1], 0.0),
        (hi[0], lo[1], 0.0),
        (hi[0], hi[1], 0.0),
        (lo[0], hi[1], 0.0),
        ts.floor_albedo,
        0,
    )
    hw = ts.hallway_half_width_m
    parts = [floor]
    parts += _walls(_offset_rectilinear(poly, hw), ts.wall_height_m, ts.wall_albedo, inward=True)
    parts += _walls(_offset_rectilinear(poly, -hw), ts.wall_height_m, ts.wall_albedo, inward=False)
    return Terrain(
        name, MeshPart.concat(parts), np.array([[0.0, 0.0, 1.0, 0.0]]), path, course, None
    )
