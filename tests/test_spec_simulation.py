"""The simulate analysis of a problem file against the same run written with gforce's
own API: problems/two_finger_planar.yaml builds the thesis' §5.3.3 system of
``HandObjectSystem.two_finger_planar()`` and reproduces its runs (the slips without
internal force, none with a 10 N squeeze or with the SOCP allocation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gforce.batch.runner import run_job
from gforce.control import CoordinatedController, Gains, HandObjectSystem, thesis_circle
from gforce.sim import simulate
from gforce.spec import load_problem

ROOT = Path(__file__).resolve().parents[1]
T_FINAL = 0.4


@pytest.fixture(scope="module")
def jobs():
    return load_problem(str(ROOT / "problems" / "two_finger_planar.yaml"), overrides={
        "simulation.t_final": T_FINAL, "outputs.plots": False,
        "outputs.animation": False}).jobs


def test_the_file_builds_the_section_5_3_3_system(jobs):
    from gforce.batch.simulate import make_system

    m = jobs[0].build()
    ours = make_system(m, jobs[0].problem.simulation)
    ref = HandObjectSystem.two_finger_planar()
    np.testing.assert_allclose(ours.gravity, ref.gravity)
    g0, g1 = ours.grasp(), ref.grasp()
    np.testing.assert_allclose(g0.G, g1.G, atol=1e-12)
    np.testing.assert_allclose(g0.J_h, g1.J_h, atol=1e-9)
    q = m.q
    for f0, f1, qi in zip(ours.hand.fingers, ref.hand.fingers, ours.hand.split(q), strict=True):
        np.testing.assert_allclose(f0.chain.mass_matrix(qi), f1.chain.mass_matrix(qi),
                                   atol=1e-12)
    assert ours.obj.mass == ref.obj.mass and ours.obj.inertia == pytest.approx(ref.obj.inertia)


@pytest.mark.slow
def test_the_files_runs_equal_the_api_runs(jobs):
    system = HandObjectSystem.two_finger_planar()
    c2 = 2.0 * np.sin(np.pi / 4) - 0.1
    traj = thesis_circle(0.1, c2, 0.1)
    gains = Gains.from_damping(4.0, 1.0, d=3)
    pose0 = traj.at(0.0)[0].copy()
    pose0[0, 3] += 0.05
    s0 = system.initial_state(pose0=pose0)
    seen = set()
    for job in jobs:
        ctl = job.problem.controllers["coordinated"]
        opts = {"allocation": ctl.allocation, "squeeze": ctl.squeeze}
        if ctl.allocation == "socp":
            opts["margin"] = ctl.margin
        ref = simulate(system, CoordinatedController(system, traj, gains, **opts), traj,
                       T_FINAL, 0.002, state0=s0)
        out = run_job(job)
        assert out.status == "ok", out.result["error"]
        (sim,) = [a for a in out.result["analyses"] if a["type"] == "simulate"]
        mt = sim["metrics"]
        assert mt["slips"] == len(ref.slips)
        assert mt["smallest_cone_margin"] == pytest.approx(float(ref.margins.min()), abs=1e-9)
        assert mt["final_position_error"] == pytest.approx(
            ref.metrics["final_position_error"], rel=1e-9, abs=1e-12)
        seen.add((ctl.allocation, ctl.squeeze, mt["slips"] > 0))
    # the thesis' Figs. 5.6/5.7: slips without squeeze, none with 10 N or with the SOCP
    assert seen == {("analytic", 0.0, True), ("analytic", 10.0, False),
                    ("socp", 0.0, False), ("socp", 10.0, False)}
