"""The ``gforce`` command as a user runs it: every problem file validates and runs (short
horizons), exit codes 0/1/2, bad input reported as ``file:line:column: field: message``
with no traceback -- also over >= 500 generated malformed files -- the JSON Schema, an
unwritable output directory reported before any job, an unreachable scheduler in <= 10 s.
"""

from __future__ import annotations

import contextlib
import io
import json
import random
import re
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
import yaml

from gforce.cli import EXIT_FAILED, EXIT_INVALID, EXIT_OK, main

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((ROOT / "problems").glob("*.yaml"))
ISSUE = re.compile(r'^[^:\n]+:\d+:\d+: (?:[^\s"]|"(?:[^"\\]|\\.)*")+: .+$')


def _run(argv: list[str]) -> tuple[int, str, str]:
    """``main(argv)`` in this process: (exit code, stdout, stderr); it must not raise."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(argv, out=out)
    return code, out.getvalue(), err.getvalue()


def short_horizon(data: dict[str, Any]) -> list[str]:
    """``--set`` options that shorten every analysis and sweep of a problem file."""
    sets = []
    for i, a in enumerate(data.get("analyses", [])):
        if a.get("type") == "allocate":
            sets.append(f"analyses[{i}].wrench.t_final={20 * a['wrench']['dt']}")
        if a.get("type") == "plan_grasp":
            sets += [f"analyses[{i}].n_sweep=7", f"analyses[{i}].refine=false"]
    if data.get("simulation"):
        dt = data["simulation"]["dt"]
        sets += [f"simulation.t_final={10 * dt}", "simulation.frames=3"]
    for j, p in enumerate((data.get("sweep") or {}).get("parameters", [])):
        if "linspace" in p:
            a, b, _ = p["linspace"]
            sets.append(f"sweep.parameters[{j}].linspace=[{a}, {b}, 2]")
        if "values" in p:
            sets.append(f"sweep.parameters[{j}].values={json.dumps(p['values'][:2])}")
    return [x for s in sets for x in ("--set", s)]


def test_there_are_problem_files():
    names = {p.stem for p in PROBLEMS}
    assert {"two_finger_planar", "peg_in_hole_grasp", "three_finger_sphere",
            "friction_sweep", "four_finger_urdf"} <= names


def test_every_problem_file_validates():
    code, out, err = _run(["validate", *map(str, PROBLEMS)])
    assert code == EXIT_OK, err
    assert out.count(": ok (") == len(PROBLEMS)
    assert "friction_sweep.yaml: ok (100 jobs" in out


@pytest.mark.parametrize("path", PROBLEMS, ids=[p.stem for p in PROBLEMS])
def test_every_problem_file_runs(path, tmp_path):
    data = yaml.safe_load(path.read_text())
    code, out, err = _run(["run", str(path), "--out", str(tmp_path), *short_horizon(data)])
    assert code == EXIT_OK, out + err
    assert "Traceback" not in out + err
    folders = [d for d in tmp_path.iterdir() if d.is_dir() and not d.name.startswith(".")]
    assert folders
    for d in folders:
        res = json.loads((d / "result.json").read_text())
        assert res["status"] == "ok"
        assert res["versions"]["gforce"] and res["versions"]["clarabel"] != "not installed"
        assert res["settings"]["analyses"]
        assert len(res["analyses"]) == len(data["analyses"])
        for f in res["files"]:
            assert (d / f).stat().st_size > 0
        assert f"files: {d}" in out
    assert (tmp_path / "summary.csv").exists()


def test_the_readme_command_runs_as_a_console_script(tmp_path):
    """``gforce run problems/two_finger_planar.yaml`` through the installed script."""
    exe = Path(sys.executable).with_name("gforce")
    assert exe.exists(), "the gforce console script is not installed"
    proc = subprocess.run([str(exe), "run", "problems/two_finger_planar.yaml", "--out",
                           str(tmp_path), "--set", "simulation.t_final=0.02",
                           "--set", "simulation.frames=2"],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr
    for what in ("tracking error", "smallest cone margin", "slip events", "per control tick",
                 "files:", "track.gif", "track.csv"):
        assert what in proc.stdout, what
    assert proc.stdout.count(": ok\n") == 4


def test_schema_is_json_and_names_the_sections(tmp_path):
    code, out, _ = _run(["schema"])
    assert code == EXIT_OK
    schema = json.loads(out)
    assert {"hand", "object", "contacts", "analyses", "sweep"} <= set(schema["properties"])
    target = tmp_path / "schema.json"
    assert _run(["schema", "--out", str(target)])[0] == EXIT_OK
    assert json.loads(target.read_text()) == schema


def test_invalid_input_exits_2_with_every_issue(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("object: {mass: -1, colour: red}\ncontacts: []\nanalyses: [{type: nope}]\n")
    code, out, err = _run(["validate", str(bad)])
    assert code == EXIT_INVALID
    lines = [ln for ln in err.splitlines() if not ln.startswith("gforce:")]
    assert len(lines) == 4 and all(ISSUE.match(ln) for ln in lines), err
    assert f"{bad}:1:16: object.mass:" in err
    assert "Traceback" not in err
    code, _, err = _run(["run", str(bad), "--out", str(tmp_path / "o")])
    assert code == EXIT_INVALID and not (tmp_path / "o").exists()


def test_a_failed_run_exits_1_and_records_the_error(tmp_path):
    src = (ROOT / "problems" / "peg_in_hole_grasp.yaml").read_text()
    bad = tmp_path / "unreachable.yaml"
    bad.write_text(src.replace("bounds: [0.2, 1.98]", "bounds: [4.0, 5.0]"))
    code, out, err = _run(["run", str(bad), "--out", str(tmp_path / "o"),
                           "--set", "analyses[1].n_sweep=5"])
    assert code == EXIT_FAILED
    (folder,) = [d for d in (tmp_path / "o").iterdir() if d.is_dir()]
    res = json.loads((folder / "result.json").read_text())
    assert res["status"] == "failed" and res["error"]["analysis"] == "plan_grasp"
    assert "no parameter in the sweep gives a feasible grasp" in res["error"]["message"]
    assert "Traceback" not in out + err


def test_an_unwritable_output_directory_is_reported_before_any_job(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    t0 = time.perf_counter()
    code, out, err = _run(["batch", str(ROOT / "problems" / "friction_sweep.yaml"),
                           "--out", str(blocker / "results"), "--serial"])
    assert code == EXIT_INVALID
    assert "cannot create the output directory" in err
    assert time.perf_counter() - t0 < 30.0 and out == ""


def test_an_unreachable_scheduler_fails_fast(tmp_path):
    t0 = time.perf_counter()
    code, out, err = _run(["batch", str(ROOT / "problems" / "peg_in_hole_grasp.yaml"),
                           "--out", str(tmp_path), "--scheduler", "tcp://127.0.0.1:9",
                           "--no-progress"])
    elapsed = time.perf_counter() - t0
    assert code == EXIT_INVALID
    assert "cannot reach the Dask scheduler at 'tcp://127.0.0.1:9'" in err
    assert elapsed <= 10.0, f"took {elapsed:.1f} s"
    assert not [d for d in tmp_path.iterdir() if d.is_dir()]


# --------------------------------------------------------------------------- #
# Fuzz: >= 500 malformed files, zero tracebacks                                #
# --------------------------------------------------------------------------- #

FUZZ_BASES = ["two_finger_planar.yaml", "peg_in_hole_grasp.yaml", "three_finger_sphere.yaml",
              "four_finger_urdf.yaml"]
JUNK: list[Any] = ["text", -1.0, 0, True, None, [], {}, [1, "a"], {"k": 1}, 1e308, -5]


def _paths(data: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(data, dict):
        for k, v in data.items():
            out += _paths(v, prefix + (k,))
    elif isinstance(data, list):
        for i, v in enumerate(data):
            out += _paths(v, prefix + (i,))
    return out


def _set(data: Any, path: tuple, value: Any, delete: bool = False) -> None:
    node = data
    for c in path[:-1]:
        node = node[c]
    if delete:
        del node[path[-1]]
    else:
        node[path[-1]] = value


def _mutate(text: str, data: dict, rng: random.Random, tmp: Path) -> str:
    """One malformed variant of a problem file (text or data level)."""
    kind = rng.choice(["syntax", "syntax", "type", "type", "unknown", "missing", "negative",
                       "pose", "urdf"])
    if kind == "syntax":
        lines = text.splitlines()
        i = rng.randrange(len(lines))
        junk = rng.choice(["[", "]", "{", ": :", "\t", "- ", "&", "*nope", "'", '"', "!!x y",
                           "%", "@", "`", "  ? "])
        pos = rng.randrange(len(lines[i]) + 1)
        lines[i] = lines[i][:pos] + junk + lines[i][pos:]
        return "\n".join(lines) + "\n"
    d = json.loads(json.dumps(data))
    paths = _paths(d)
    if kind == "type":
        _set(d, rng.choice(paths), rng.choice(JUNK))
    elif kind == "unknown":
        maps = [p for p in paths if isinstance(_get(d, p), dict)] or [()]
        target = _get(d, rng.choice(maps))
        target[rng.choice(["colour", "mas", "muu", "frobnicate", "typ"])] = 1
    elif kind == "missing":
        keys = [p for p in paths if isinstance(p[-1], str)]
        _set(d, rng.choice(keys), None, delete=True)
    elif kind == "negative":
        nums = [p for p in paths if isinstance(_get(d, p), (int, float))
                and not isinstance(_get(d, p), bool)] or [("object", "mass")]
        p = rng.choice([q for q in nums if q[-1] in ("mass", "mu", "radius", "gamma", "dt")]
                       or nums)
        _set(d, p, -abs(float(_get(d, p)) or 1.0) - rng.random())
    elif kind == "pose":
        m = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]]
        r, c = rng.randrange(3), rng.randrange(3)
        m[r][c] += rng.choice([0.3, -2.0, 1.0])
        d["object"]["pose"] = rng.choice([{"matrix": m}, {"rotation": [row[:3] for row in m[:3]]}])
    else:  # urdf
        urdf = (ROOT / "problems" / "hands" / "four_finger_hand.urdf").read_text()
        choice = rng.choice(["missing", "tree", "xml"])
        if choice == "missing":
            urdf = urdf.replace('<child link="link_2.0"/>', '<child link="link_2.9"/>', 1)
        elif choice == "tree":
            urdf = urdf.replace('<parent link="link_1.0"/><child link="link_2.0"/>',
                                '<parent link="link_1.0"/><child link="link_6.0"/>', 1)
        else:
            urdf = urdf.replace("</joint>", "</joint", 1)
        f = tmp / f"hand_{rng.randrange(10**9)}.urdf"
        f.write_text(urdf)
        tips = ["link_3.0_tip", "link_7.0_tip", "link_11.0_tip", "link_15.0_tip"]
        d = json.loads(json.dumps(yaml.safe_load(
            (ROOT / "problems" / "four_finger_urdf.yaml").read_text())))
        d["hand"]["urdf"]["file"] = str(f)
        d["hand"]["urdf"]["fingertips"] = [{"link": t} for t in tips]
    return yaml.safe_dump(d, sort_keys=False)


def _get(d: Any, p: tuple) -> Any:
    for c in p:
        d = d[c]
    return d


@pytest.mark.slow
def test_fuzz_malformed_files_never_traceback(tmp_path, monkeypatch):
    rng = random.Random(20261216)
    bases = [((ROOT / "problems" / n).read_text(),
              yaml.safe_load((ROOT / "problems" / n).read_text())) for n in FUZZ_BASES]
    invalid = valid = 0
    monkeypatch.chdir(tmp_path)
    k = 0
    while invalid < 500:
        k += 1
        assert k < 1500, f"only {invalid} of {k} mutations were invalid"
        text, data = bases[k % len(bases)]
        f = tmp_path / f"m{k}.yaml"
        f.write_text(_mutate(text, data, rng, tmp_path))
        code, out, err = _run(["validate", str(f)])
        assert "Traceback" not in out + err
        assert code in (EXIT_OK, EXIT_INVALID), (f.read_text(), err)
        if code == EXIT_OK:
            valid += 1
            continue
        invalid += 1
        issues = [ln for ln in err.splitlines() if not ln.startswith("gforce:")]
        assert issues and all(ISSUE.match(ln) for ln in issues), (f.read_text(), err)
        n_lines = len(f.read_text().splitlines())
        for ln in issues:
            line = int(ln[len(str(f)) + 1:].split(":")[0]) if ln.startswith(str(f)) else None
            if line is not None:
                assert 1 <= line <= max(n_lines, 1), (ln, n_lines)
    assert invalid >= 500


def test_batch_runs_a_folder_of_problem_files(tmp_path):
    folder = tmp_path / "probs"
    folder.mkdir()
    for name in ("peg_in_hole_grasp.yaml", "ball_on_plane.yaml"):
        (folder / name).write_text((ROOT / "problems" / name).read_text())
    code, out, err = _run(["batch", str(folder), "--serial", "--no-progress", "--out",
                           str(tmp_path / "o"), "--set", "outputs.plots=false"])
    assert code == EXIT_OK, err
    assert "2 jobs: 2 run, 0 already finished, 0 failed" in out
    code, out, _ = _run(["batch", str(folder), "--serial", "--no-progress", "--resume",
                         "--out", str(tmp_path / "o"), "--set", "outputs.plots=false"])
    assert code == EXIT_OK and "2 jobs: 0 run, 2 already finished" in out


def test_a_bad_set_option_is_invalid_input(tmp_path):
    code, _, err = _run(["validate", str(ROOT / "problems" / "ball_on_plane.yaml"),
                         "--set", "contacts[5].mu=0.3"])
    assert code == EXIT_INVALID and "--set:1:1: contacts[5].mu:" in err
    code, _, err = _run(["validate", str(ROOT / "problems" / "ball_on_plane.yaml"),
                         "--set", "object.mass=-2"])
    assert code == EXIT_INVALID and "object.mass: Input should be greater than 0" in err
