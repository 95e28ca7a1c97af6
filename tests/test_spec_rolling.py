"""The rolling analyses of a problem file: problems/ball_on_plane.yaml's Chow test and
Algorithm 4.3 against gforce.rolling called directly, Ex. 4.5's equal balls (not
controllable), and the schema's refusals."""

from __future__ import annotations

from pathlib import Path

import pytest

from gforce.batch.runner import run_job
from gforce.contact import ContactCoordinates
from gforce.rolling import RollingPair, plan_sphere_on_plane
from gforce.spec import SpecErrors, load_problem
from gforce.surfaces import Plane, Sphere

ROOT = Path(__file__).resolve().parents[1]
BALL = ROOT / "problems" / "ball_on_plane.yaml"


def _metrics(out, kind):
    (a,) = [a for a in out.result["analyses"] if a["type"] == kind]
    return a["metrics"]


def test_ball_on_plane_file_equals_the_library():
    (job,) = load_problem(str(BALL), overrides={"outputs.plots": False}).jobs
    out = run_job(job)
    assert out.status == "ok", out.result["error"]
    chow = _metrics(out, "chow")
    pair = RollingPair(Sphere(1.0), Plane())
    ref = pair.accessibility(pair.configuration([0.2, 0.3], [0.0, 0.0], 0.4), 3)
    assert chow["rank"] == ref.rank == 5 and chow["locally_controllable"]
    plan = _metrics(out, "rolling_plan")
    p0 = ContactCoordinates([0.2, 0.3], [0.0, 0.0], 0.4)
    pf = ContactCoordinates([-0.6, 2.0], [2.0, 1.0], -1.0)
    direct = plan_sphere_on_plane(p0, pf)
    assert plan["error"] < 1e-6
    assert plan["duration"] == pytest.approx(direct.duration, rel=1e-12)
    assert plan["segments"] == len(direct.segments)
    assert plan["steps"] == ["1", "2A", "2B", "3"]
    assert "algorithm_4_3.csv" in out.files


def test_equal_balls_are_not_controllable(tmp_path):
    text = BALL.read_text().replace("surface: {type: plane}",
                                    "surface: {type: sphere, radius: 1.0}")
    text = text.split("  - type: rolling_plan")[0]
    f = tmp_path / "balls.yaml"
    f.write_text(text)
    (job,) = load_problem(str(f)).jobs
    chow = _metrics(run_job(job), "chow")
    assert chow["rank"] < 5 and not chow["locally_controllable"]


def test_algorithm_4_3_needs_a_ball_on_a_plane(tmp_path):
    f = tmp_path / "e.yaml"
    f.write_text(BALL.read_text().replace("shape: {type: sphere, radius: 1.0}",
                                          "shape: {type: ellipsoid, axes: [1.0, 0.8, 0.6]}")
                 .replace("point: [0.0, 0.0, -1.0]}", "point: [0.0, 0.0, -0.6]}"))
    with pytest.raises(SpecErrors) as ei:
        load_problem(str(f))
    (issue,) = ei.value.issues
    assert issue.field == "analyses[1].method" and "Algorithm 4.3" in issue.message
