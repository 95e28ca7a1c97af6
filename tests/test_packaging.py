"""The repository as a new user meets it: declared dependencies, self-contained files.

* every module the ``dev`` extra promises imports (a missing test dependency
  must fail here, not silently skip the tests that use it);
* no tracked file points at a document outside the repository.
"""

from __future__ import annotations

import importlib
import re
import subprocess
import sys
from pathlib import Path

import pytest

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    tomllib = pytest.importorskip("tomli")

ROOT = Path(__file__).resolve().parents[1]

# distribution name -> import name, where they differ
IMPORT_NAME = {"pin": "pinocchio", "modern-robotics": "modern_robotics", "pyyaml": "yaml"}


def _requirement_name(req: str) -> str:
    return re.split(r"[\s<>=!~;\[]", req, maxsplit=1)[0].strip().lower()


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


@pytest.mark.parametrize(
    "req", _pyproject()["project"]["dependencies"]
    + _pyproject()["project"]["optional-dependencies"]["dev"])
def test_declared_dependency_imports(req):
    """Each declared dependency is installed and importable."""
    dist = _requirement_name(req)
    mod = IMPORT_NAME.get(dist, dist.replace("-", "_"))
    importlib.import_module(mod)


def _tracked_files() -> list[Path]:
    try:
        out = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return [ROOT / f for f in out.splitlines() if f]


def test_no_file_points_outside_the_repository():
    """Nothing refers to a sibling folder or to a design document the repository lacks."""
    outside = re.compile(r"\.\./shared|DESIGN\.md|DESIGN §")
    bad = []
    for f in _tracked_files():
        if f.suffix in {".png", ".gif", ".so", ".pdf"} or not f.is_file():
            continue
        try:
            text = f.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for i, line in enumerate(text.splitlines(), 1):
            if outside.search(line) and f.name != "test_packaging.py":
                bad.append(f"{f.relative_to(ROOT)}:{i}: {line.strip()}")
    assert not bad, "files point outside the repository:\n" + "\n".join(bad)


def test_every_c_source_is_package_data():
    """The C kernels are read with importlib.resources at run time: each ``.c`` file under
    gforce/ must be matched by ``[tool.setuptools.package-data]``, or a wheel lacks it."""
    import fnmatch

    data = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"][
        "package-data"]
    missing = []
    for path in sorted((ROOT / "gforce").rglob("*.c")):
        rel = path.relative_to(ROOT)
        package = ".".join(rel.parent.parts)
        if not any(fnmatch.fnmatch(path.name, pat) for pat in data.get(package, [])):
            missing.append(str(rel))
    assert not missing, f"C sources not shipped as package data: {missing}"
