"""gforce.spec: the loader's positions, the schema's errors (every one, located), the
model a file builds (against gforce.models' own hand), the JSON Schema (checked by an
independent validator) and the URDF hand against Pinocchio's model of the same file."""

from __future__ import annotations

import json
import re
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from gforce.errors import SpecError
from gforce.models import two_finger_planar
from gforce.spec import SpecErrors, json_schema, load_problem, parse_yaml
from gforce.spec.urdf import URDFError, read_urdf, read_urdf_text

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
URDF = PROBLEMS / "hands" / "four_finger_hand.urdf"
LINE = re.compile(r"^(?P<file>[^:\n]+):(?P<line>\d+):(?P<col>\d+): (?P<field>\S+): (?P<msg>.+)$")

BASE = textwrap.dedent("""\
    name: base
    hand:
      fingers:
        - {base: {position: [1.0, 0.0]}, planar: {lengths: [1.0, 1.0]}}
        - {base: {position: [-1.0, 0.0]}, planar: {lengths: [1.0, 1.0], axes: [1, -1]}}
    object:
      mass: 1.0
      planar: true
      pose: {position: [0.0, 1.2]}
    contacts:
      - {model: point, mu: 0.5, point: [1.0, 0.0], normal: [1.0, 0.0]}
      - {model: point, mu: 0.5, point: [-1.0, 0.0], normal: [-1.0, 0.0]}
    configuration: {q: [0.8, 1.5, 2.3, 1.5], ik: true}
    analyses:
      - {type: force_closure}
    """)


def _write(tmp_path: Path, text: str, name: str = "p.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _issues(path: Path) -> list[dict]:
    with pytest.raises(SpecErrors) as ei:
        load_problem(str(path))
    out = []
    for line in str(ei.value).splitlines():
        m = LINE.match(line)
        assert m, f"not file:line:column: field: message -> {line!r}"
        out.append({**m.groupdict(), "line": int(m["line"]), "col": int(m["col"])})
    return out


# --------------------------------------------------------------------------- #
# The loader                                                                   #
# --------------------------------------------------------------------------- #

def test_loader_positions_of_values_and_keys():
    doc = parse_yaml(BASE, "b.yaml")
    assert doc.value_mark(("object", "mass")) == (7, 9)
    assert doc.key_mark(("object", "mass")) == (7, 3)
    line = BASE.splitlines()[11]
    col = line.index("normal: [") + len("normal: [") + 1
    assert doc.value_mark(("contacts", 1, "normal", 0)) == (12, col)
    assert doc.data["contacts"][1]["normal"] == [-1.0, 0.0]


@pytest.mark.parametrize("text, line, col, what", [
    ("a: [1, 2\n", 1, 9, "expected ','"),
    ("a: 1\na: 2\n", 2, 1, "duplicate key 'a'"),
    ("a: !!python/object/apply:os.system ['true']\n", 1, 4, "unsupported YAML tag"),
    ("a: &x [*x]\n", 1, 4, "recursive alias"),
    ("x: 1\n---\ny: 2\n", 3, 1, "more than one YAML document"),
    ("{1: 2}\n", 1, 2, "mapping keys must be plain names"),
])
def test_loader_rejects_with_position(text, line, col, what):
    with pytest.raises(SpecErrors) as ei:
        parse_yaml(text, "f.yaml")
    issue = ei.value.issues[0]
    assert (issue.line, issue.column) == (line, col)
    assert what in issue.message


def test_loader_alias_bomb_is_refused():
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 8):
        prev = f"*a{i - 1}"
        lines.append(f"a{i}: &a{i} [{', '.join([prev] * 10)}]")
    with pytest.raises(SpecErrors, match="expands to more than"):
        parse_yaml("\n".join(lines) + "\n", "bomb.yaml")


def test_merge_keys_keep_the_given_keys_and_their_positions():
    doc = parse_yaml("base: &b {x: 1, y: 2}\nd:\n  <<: *b\n  y: 3\n", "m.yaml")
    assert doc.data["d"] == {"x": 1, "y": 3}
    assert doc.value_mark(("d", "y")) == (4, 6)


# --------------------------------------------------------------------------- #
# The schema's errors                                                          #
# --------------------------------------------------------------------------- #

def test_every_schema_error_of_a_file_at_once(tmp_path):
    bad = (BASE.replace("mass: 1.0", "mass: -1.0")
               .replace("mu: 0.5, point: [1.0", "mu: -0.2, point: [1.0")
               .replace("planar: true", "planar: true\n  colour: red")
               .replace("lengths: [1.0, 1.0]}}", "lengths: [1.0, \"one\"]}}", 1))
    issues = _issues(_write(tmp_path, bad))
    by_field = {i["field"]: i for i in issues}
    assert set(by_field) == {"object.mass", "contacts[0].mu", "object.colour",
                             "hand.fingers[0].planar.lengths[1]"}
    assert by_field["object.mass"]["line"] == 7 and "greater than 0" in by_field[
        "object.mass"]["msg"]
    assert by_field["object.colour"]["line"] == 9 and by_field["object.colour"]["col"] == 3
    assert "unknown field 'colour'" in by_field["object.colour"]["msg"]
    assert by_field["contacts[0].mu"]["line"] == 12
    text = (tmp_path / "p.yaml").read_text().splitlines()
    for i in issues:       # each position is inside the file, on the value it names
        assert 1 <= i["line"] <= len(text) and 1 <= i["col"] <= len(text[i["line"] - 1]) + 1


def test_the_first_issue_is_the_spec_errors_location(tmp_path):
    bad = BASE.replace("planar: true", "planar: true\n  colour: red")
    with pytest.raises(SpecError) as ei:        # the base class carries the column
        load_problem(str(_write(tmp_path, bad)))
    e = ei.value
    assert isinstance(e, SpecErrors) and isinstance(e, ValueError)
    assert (e.file, e.line, e.column, e.field) == (str(tmp_path / "p.yaml"), 9, 3,
                                                  "object.colour")
    base = SpecError("unknown field", file="q.yaml", line=4, column=2, field="a.b")
    assert str(base) == "q.yaml:4:2: a.b: unknown field" and base.column == 2
    assert str(SpecError("no such file", file="q.yaml")) == "q.yaml: no such file"


def test_missing_fields_and_suggestions(tmp_path):
    text = BASE.replace("object:\n  mass: 1.0\n", "object:\n  mas: 1.0\n")
    assert text != BASE
    issues = _issues(_write(tmp_path, text))
    fields = {i["field"]: i["msg"] for i in issues}
    assert fields["object.mass"] == "required field missing"
    assert "did you mean 'mass'" in fields["object.mas"]


def test_a_pose_that_is_not_a_rigid_transform(tmp_path):
    text = BASE.replace("pose: {position: [0.0, 1.2]}",
                        "pose: {rotation: [[1, 0, 0], [0, 1, 0.1], [0, 0, 1]]}")
    (issue,) = _issues(_write(tmp_path, text))
    assert issue["field"] == "object.pose.rotation" and "not a rotation matrix" in issue["msg"]
    text = BASE.replace("pose: {position: [0.0, 1.2]}",
                        "pose: {matrix: [[1, 0, 0, 0], [0, 1, 0, 1.2], [0, 0, 1, 0], "
                        "[0, 0, 1, 1]]}")
    (issue,) = _issues(_write(tmp_path, text))
    assert issue["field"] == "object.pose.matrix" and "last row" in issue["msg"]


def test_relations_between_sections(tmp_path):
    text = (BASE.replace("configuration: {q: [0.8, 1.5, 2.3, 1.5], ik: true}",
                         "configuration: {q: [0.8, 1.5, 2.3]}")
                .replace("- {type: force_closure}", "- {type: quality, wrench_task: w, "
                         "twist_task: t}"))
    issues = _issues(_write(tmp_path, text))
    msgs = {i["field"]: i["msg"] for i in issues}
    assert "4 joints, q has 3" in msgs["configuration.q"]
    assert "no task named 'w'" in msgs["analyses[0].wrench_task"]


def test_an_unreachable_contact_is_located_at_the_contact(tmp_path):
    text = BASE.replace("point: [1.0, 0.0], normal", "point: [3.0, 0.0], normal")
    (issue,) = _issues(_write(tmp_path, text))
    assert issue["field"] == "contacts[0]" and "cannot reach" in issue["msg"]
    assert issue["line"] == 11


def test_a_sweep_value_that_breaks_a_job_is_located_at_the_sweep(tmp_path):
    text = BASE + "sweep: {parameters: [{path: 'contacts[*].mu', values: [0.5, -1.0]}]}\n"
    issues = _issues(_write(tmp_path, text))
    assert {i["field"] for i in issues} == {"contacts[0].mu", "contacts[1].mu"}
    assert all(i["line"] == 16 and "sweep job 1" in i["msg"] for i in issues)


# --------------------------------------------------------------------------- #
# What a file builds                                                           #
# --------------------------------------------------------------------------- #

def test_the_two_finger_file_builds_the_models_hand():
    job = load_problem(str(PROBLEMS / "peg_in_hole_grasp.yaml")).jobs[0]
    m = job.build()
    ref = two_finger_planar(mu=0.5)
    g = ref.grasp_at(np.pi / 4)
    np.testing.assert_allclose(m.q, ref.configuration(np.pi / 4)[0], atol=1e-9)
    np.testing.assert_allclose(m.grasp.G, g.G, atol=1e-12)
    np.testing.assert_allclose(m.grasp.J_h, g.J_h, atol=1e-9)


def test_job_ids_hash_the_content(tmp_path):
    a = load_problem(str(_write(tmp_path, BASE, "a.yaml"))).jobs[0]
    b = load_problem(str(_write(tmp_path, BASE.replace("name: base\n", "name: base\n\n# c\n"),
                                "b.yaml"))).jobs[0]
    c = load_problem(str(_write(tmp_path, BASE.replace("mu: 0.5", "mu: 0.6", 1),
                                "c.yaml"))).jobs[0]
    assert a.id == b.id != c.id


def test_json_schema_accepts_every_problem_file_and_rejects_bad_ones():
    jsonschema = pytest.importorskip("jsonschema")
    schema = json_schema()
    jsonschema.Draft202012Validator.check_schema(schema)
    v = jsonschema.Draft202012Validator(schema)
    files = sorted(PROBLEMS.glob("*.yaml"))
    assert files
    for f in files:
        data = yaml.safe_load(f.read_text())
        errors = list(v.iter_errors(data))
        assert not errors, f"{f.name}: {errors[0].message}"
    data = yaml.safe_load(BASE)
    data["object"]["mass"] = "heavy"
    assert list(v.iter_errors(data))
    json.dumps(schema)


# --------------------------------------------------------------------------- #
# URDF                                                                         #
# --------------------------------------------------------------------------- #

TIPS = ["link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"]


def test_urdf_hand_agrees_with_pinocchio():
    """Fingertip poses, body Jacobians and each finger's mass matrix against Pinocchio's
    model of the same file, at random configurations within the joint limits."""
    pin = pytest.importorskip("pinocchio")
    hand = read_urdf(str(URDF), "palm_link", [(t, [0.0, 0.0, 0.0]) for t in TIPS])
    assert len(hand.joint_names) == 16 and [f.chain.n for f in hand.fingers] == [4, 4, 4, 4]
    model = pin.buildModelFromUrdf(str(URDF))
    data = model.createData()
    idx = [model.joints[model.getJointId(n)].idx_q for n in hand.joint_names]
    rng = np.random.default_rng(3)
    palm = model.getFrameId("palm_link")
    for _ in range(20):
        q = rng.uniform(hand.lower, hand.upper)
        qp = pin.neutral(model)
        qp[idx] = q
        pin.forwardKinematics(model, data, qp)
        pin.updateFramePlacements(model, data)
        pin.computeJointJacobians(model, data, qp)
        M = pin.crba(model, data, qp)
        oMp = data.oMf[palm]
        offs = np.cumsum([0] + [f.chain.n for f in hand.fingers])
        for i, (f, tip) in enumerate(zip(hand.fingers, TIPS, strict=True)):
            qi = q[offs[i]:offs[i + 1]]
            fid = model.getFrameId(tip)
            ref = (oMp.inverse() * data.oMf[fid]).homogeneous
            np.testing.assert_allclose(f.pose(qi), ref, atol=1e-9)
            J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)
            cols = idx[offs[i]:offs[i + 1]]
            np.testing.assert_allclose(f.chain.jacobian(qi, "body"), J[:, cols], atol=1e-9)
            Mi = np.triu(M)[np.ix_(cols, cols)]
            Mi = Mi + np.triu(Mi, 1).T
            np.testing.assert_allclose(f.chain.mass_matrix(qi), Mi, atol=1e-9, rtol=1e-9)


def _tree(extra: str) -> str:
    return textwrap.dedent(f"""\
        <robot name="t">
          <link name="palm"/>
          <link name="a"/>
          <link name="b"/>
          <joint name="j1" type="revolute"><parent link="palm"/><child link="a"/>
            <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
        {extra}</robot>
        """)


@pytest.mark.parametrize("extra, tip, what, line", [
    ('  <joint name="j2" type="revolute"><parent link="a"/><child link="zz"/>'
     '<axis xyz="0 1 0"/></joint>\n', "a", "child link 'zz', which the file does not define", 7),
    ('  <joint name="j2" type="revolute"><parent link="palm"/><child link="a"/>'
     '<axis xyz="0 1 0"/></joint>\n', "a", "two parent joints", 7),
    ('  <joint name="j2" type="revolute"><parent link="a"/><child link="b"/>'
     '<axis xyz="0 1 0"/></joint>\n  <joint name="j3" type="fixed"><parent link="b"/>'
     '<child link="palm"/></joint>\n', "b", "cycle", None),
    ("", "nope", "no link named 'nope'", None),
    ('  <joint name="j2" type="floating"><parent link="a"/><child link="b"/></joint>\n',
     "b", "is floating", 7),
])
def test_urdf_structure_errors(extra, tip, what, line):
    with pytest.raises(URDFError) as ei:
        read_urdf_text(_tree(extra), "palm", [(tip, [0, 0, 0])])
    assert what in str(ei.value)
    if line is not None:
        assert ei.value.urdf_line == line


def test_a_bad_urdf_is_reported_at_the_files_field(tmp_path):
    (tmp_path / "h.urdf").write_text(_tree(
        '  <joint name="j2" type="revolute"><parent link="a"/><child link="zz"/>'
        '<axis xyz="0 1 0"/></joint>\n'))
    text = textwrap.dedent("""\
        hand:
          urdf: {file: h.urdf, palm: palm, fingertips: [{link: a}]}
        object: {mass: 1.0}
        contacts: [{model: frictionless, at: fingertip, normal: [1.0, 0.0, 0.0]}]
        configuration: {q: [0.0]}
        analyses: [{type: force_closure}]
        """)
    (issue,) = _issues(_write(tmp_path, text))
    assert issue["field"] == "hand.urdf.file" and issue["line"] == 2 and issue["col"] == 16
    assert "URDF line 7" in issue["msg"]


def test_random_sweeps_are_seeded_and_within_their_ranges(tmp_path):
    sweep = ("sweep:\n  mode: random\n  samples: 12\n  seed: 7\n  parameters:\n"
             "    - {path: 'contacts[*].mu', uniform: [0.2, 0.9]}\n"
             "    - {path: object.mass, loguniform: [0.1, 10.0]}\n"
             "    - {path: 'analyses[0].tol', choice: [1.0e-7, 1.0e-6]}\n")
    f = _write(tmp_path, BASE + sweep)
    a, b = load_problem(str(f)).jobs, load_problem(str(f)).jobs
    assert [j.id for j in a] == [j.id for j in b] and len({j.id for j in a}) == 12
    for j in a:
        mu = j.overrides["contacts[*].mu"]
        assert 0.2 <= mu <= 0.9 and all(c.mu == mu for c in j.problem.contacts)
        assert 0.1 <= j.problem.object.mass <= 10.0
        assert j.problem.analyses[0].tol in (1e-7, 1e-6)
    other = load_problem(str(_write(tmp_path, BASE + sweep.replace("seed: 7", "seed: 8"),
                                    "q.yaml"))).jobs
    assert [j.id for j in other] != [j.id for j in a]


def test_sweep_cases_set_fields_together(tmp_path):
    sweep = ("sweep:\n  cases:\n    - {'contacts[0].mu': 0.3, 'contacts[1].mu': 0.4}\n"
             "    - {'contacts[0].mu': 0.6}\n  parameters:\n"
             "    - {path: object.mass, values: [1.0, 2.0]}\n")
    jobs = load_problem(str(_write(tmp_path, BASE + sweep))).jobs
    got = [(j.problem.contacts[0].mu, j.problem.contacts[1].mu, j.problem.object.mass)
           for j in jobs]
    assert got == [(0.3, 0.4, 1.0), (0.3, 0.4, 2.0), (0.6, 0.5, 1.0), (0.6, 0.5, 2.0)]
