"""gforce.sim.plots: PNG plots and the animated GIF of a planar run (Agg, tmp_path)."""

from __future__ import annotations

import matplotlib
import numpy as np
import pytest
from PIL import Image

from gforce.control.system import HandObjectSystem
from gforce.sim import WrenchPulse, simulate, static_hold
from gforce.sim.plots import (
    animate_planar,
    joint_points,
    plot_contact_forces,
    plot_internal_force,
    plot_tracking,
)

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def run():
    system = HandObjectSystem.two_finger_planar()
    s0 = system.initial_state()
    g = system.grasp(s0.q, s0.pose)
    tau = static_hold(g, system.hand, s0.q, system.gravity, 10.0)[0]
    res = simulate(system, lambda t, s: tau, None, 0.3, 1e-3,
                   disturbance=WrenchPulse(0.1, 0.05, [0.0, -40.0, 0.0]))
    assert res.slips                                   # the pulse makes it slip
    return system, g, res


def test_joint_points_end_at_the_fingertips(run):
    system, _, res = run
    for f, q in zip(system.hand.fingers, system.hand.split(res.q[0]), strict=True):
        P = joint_points(f, q)
        assert P.shape == (3, 3)
        np.testing.assert_allclose(P[-1], f.pose(q)[:3, 3], atol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(np.diff(P, axis=0), axis=1), [1.0, 1.0],
                                   atol=1e-12)


def test_png_plots(run, tmp_path):
    system, g, res = run
    for p in (plot_tracking(res, tmp_path / "track.png"),
              plot_internal_force(res, tmp_path / "force.png"),
              plot_contact_forces(res, g.cones, g.offsets, tmp_path / "cones.png")):
        with Image.open(p) as im:
            assert im.format == "PNG" and im.size[0] > 300


def test_animated_gif(run, tmp_path):
    system, _, res = run
    p = animate_planar(res, system, tmp_path / "hand.gif", frames=8, block=(2.0, 2.0))
    with Image.open(p) as im:
        assert im.format == "GIF" and im.n_frames >= 6
        frames = []
        for i in (0, 3):                    # t = 0 and t = 0.13 s, inside the pulse
            im.seek(i)
            frames.append(np.asarray(im.convert("RGB")).astype(int))

    def red(a):
        return int(((a[..., 0] > 180) & (a[..., 1] < 100) & (a[..., 2] < 100)).sum())

    assert red(frames[0]) == 0 < 20 < red(frames[1])     # cones turn red while slipping
