"""Terrains: ramps, stairs, clutter, hallway -- footfalls on whole ground pieces, truth planes."""

from __future__ import annotations

import numpy as np
import pytest

from vdga.sim import WalkConfig, WalkSimulator


@pytest.mark.parametrize("deg", [6.0, -4.0])
def test_ramp_truth_plane_and_foot_on_slope(deg):
    sim = WalkSimulator(WalkConfig(terrain=f"ramp:{deg}", duration_s=12.0, seed=1))
    kin = sim.kinematics
    on = np.abs(kin.slope - np.radians(deg)) < 1e-9
    assert on.sum() >= 3  # several strides on the ramp
    # Heel contact points lie on the terrain surface; the stance foot is pitched with it.
    z, _, slope = sim.terrain.support(kin.heel_w[:, :2])
    np.testing.assert_allclose(kin.heel_w[:, 2], z, atol=1e-12)
    np.testing.assert_allclose(kin.slope, slope, atol=1e-12)
    t = np.linspace(0.5, 11.5, 200)
    T_wc, _ = sim.camera_and_foot_pose(t)
    planes, _ = sim.ground_truth(T_wc)
    tilt = np.degrees(np.arccos(planes[:, 2]))
    assert np.any(np.abs(tilt - abs(deg)) < 1e-6) and np.any(tilt < 1e-6)
    # The plane passes through the ground under the camera: a x + b y + c z + d = 0.
    zc, _, _ = sim.terrain.support(T_wc[:, :2, 3])
    pts = np.column_stack([T_wc[:, :2, 3], zc])
    np.testing.assert_allclose(
        np.einsum("ij,ij->i", planes[:, :3], pts) + planes[:, 3], 0.0, atol=1e-9
    )


def test_stairs_feet_on_whole_treads():
    sim = WalkSimulator(WalkConfig(terrain="stairs", duration_s=15.0, seed=2))
    kin, tr = sim.kinematics, sim.terrain
    f = kin.gait.foot
    heel = kin.heel_w
    rises = np.diff(heel[:, 2])
    two_steps = 2 * sim.config.terrain_sizes.stair_rise_m
    assert rises.max() == pytest.approx(two_steps, abs=1e-9)  # two steps per stride up
    assert rises.min() == pytest.approx(-two_steps, abs=1e-9)  # and down
    # Every sole (heel to toe) lies within one level piece at the heel's height.
    for x in (heel[:, 0] - f.heel_back_m, heel[:, 0] + f.length_m - f.heel_back_m - 1e-6):
        z, _, slope = tr.support(np.column_stack([x, np.zeros_like(x)]))
        np.testing.assert_allclose(z, heel[:, 2], atol=1e-9)
        assert np.all(slope == 0)


def test_clutter_boxes_beside_the_walking_line():
    sim = WalkSimulator(WalkConfig(terrain="clutter", duration_s=10.0, seed=3))
    m = sim.terrain.mesh
    boxes = m.vertices[m.triangles[m.plane_id == -1].ravel()]
    assert len(boxes) > 0
    centres = boxes.reshape(-1, 36, 3).mean(axis=1)  # 12 triangles per box
    assert np.abs(centres[:, 1]).min() >= 0.35  # centres at least 0.35 m off the line
    # No box under any footfall.
    heel = sim.kinematics.heel_w
    for b0 in range(0, len(boxes), 36):
        bb = boxes[b0 : b0 + 36]
        lo, hi = bb.min(axis=0), bb.max(axis=0)
        inside = (
            (heel[:, 0] > lo[0] - 0.25)
            & (heel[:, 0] < hi[0] + 0.05)
            & (np.abs(heel[:, 1] - (lo[1] + hi[1]) / 2) < (hi[1] - lo[1]) / 2 + 0.05)
        )
        assert not inside.any()


def test_hallway_walls_in_view_sometimes():
    sim = WalkSimulator(WalkConfig(terrain="hallway", duration_s=30.0, seed=1))
    t = np.arange(0.5, 30.0, 0.5) + sim.config.mount.timeshift_cam_imu_s
    T_wc, _ = sim.camera_and_foot_pose(t)
    wall_frac = []
    for i in range(len(t)):
        z, _, _, pid = sim.renderer.true_depth(T_wc[i], None)
        wall_frac.append(np.mean((pid == -1) & np.isfinite(z) & (z < 4.0)))
    wall_frac = np.array(wall_frac)
    assert wall_frac.max() > 0.05  # walls appear (late swing, looking far)
    assert np.median(wall_frac) < 0.05  # but the floor dominates


def test_stepping_down_lands_on_the_forefoot_and_the_fsr_sees_the_heel_later():
    sim = WalkSimulator(WalkConfig(terrain="stairs", duration_s=20.0, seed=2))
    kin = sim.kinematics
    down = np.flatnonzero(kin.step_down)
    down = down[(kin.t_hs[down] > 1.0) & (kin.t_hs[down] < 18.0)]
    assert len(down) >= 2
    g = kin.gait
    for k in down:
        k_abs = kin.k0 + k
        t = kin._time_of_phase(np.linspace(k_abs, k_abs + g.foot_flat_phase, 12))
        st = kin.state(t)
        # The metatarsal pivot stays put while the heel comes down onto the tread.
        pivot = st.p_w_foot + st.R_w_foot.apply([g.foot.toe_pivot_x_m, 0.0, 0.0])
        assert np.ptp(pivot, axis=0).max() < 1e-9
        assert st.p_w_foot[0, 2] > kin.heel_w[k, 2] + 0.03  # heel up at contact
        # The heel FSR crosses 2.1 V at heel contact (foot flat), not at initial contact.
        tt = kin.t_hs[k] + np.arange(0.0, 0.3, 1e-3)
        v = sim.fsr_model.clean_voltage(
            tt, kin.t_hs, kin.stride_index(tt), kin.heel_contact_delay_s
        )
        t_cross = tt[np.argmax(v > 2.1)]
        assert t_cross - kin.t_hs[k] == pytest.approx(kin.heel_contact_delay_s[k], abs=0.006)
