"""Shared fixtures: short simulated walks, rendered once per test session.

Each ``sim_walk_*`` fixture returns ``(path, SimWalkResult)`` of a few-second walk written
to a session temporary folder (the mount is beside it as ``<stem>.mount.yaml``). Tests of
every area may read them; they must not modify the files.
"""

from __future__ import annotations

import pytest


def _walk(tmp_path_factory, name: str, **kw):
    from vdga.sim import WalkConfig, simulate_walk

    folder = tmp_path_factory.mktemp(f"sim_{name}")
    path = folder / f"{name}.bag"
    cfg = WalkConfig(**{"duration_s": 5.0, "seed": 1, **kw})
    return path, simulate_walk(path, cfg)


@pytest.fixture(scope="session")
def sim_walk_level(tmp_path_factory):
    """5 s level walk (seed 1, cadence 1.02 +- 0.11), ROS1 bag."""
    return _walk(tmp_path_factory, "level", terrain="level")


@pytest.fixture(scope="session")
def sim_walk_ramp(tmp_path_factory):
    """5 s walk onto a 6 deg ramp (starts 1 m before the ramp foot), ROS1 bag."""
    return _walk(tmp_path_factory, "ramp", terrain="ramp:6")


@pytest.fixture(scope="session")
def sim_walk_stairs(tmp_path_factory):
    """6 s walk up stairs (starts 2 m before the first step), ROS1 bag."""
    return _walk(tmp_path_factory, "stairs", terrain="stairs", duration_s=6.0)


@pytest.fixture(scope="session")
def sim_walk_clutter(tmp_path_factory):
    """5 s level walk with boxes beside the walking line, ROS1 bag."""
    return _walk(tmp_path_factory, "clutter", terrain="clutter")


@pytest.fixture(scope="session")
def sim_walk_hallway(tmp_path_factory):
    """6 s of the hallway course (clockwise lap start, walls in view), ROS1 bag."""
    return _walk(tmp_path_factory, "hallway", terrain="hallway", duration_s=6.0)
