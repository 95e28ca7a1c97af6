"""Shared by the packaging tests of the compiled parts: the package as a user installs it --
a non-editable wheel built from the repository's files, unpacked into a site directory."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _tracked_tree(dest: Path) -> Path:
    """The repository's tracked (and untracked, not ignored) files copied to ``dest``."""
    files = subprocess.run(["git", "ls-files", "-co", "--exclude-standard"], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()
    for f in files:
        src = ROOT / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            (dest / f).write_bytes(src.read_bytes())
    return dest


def installed_wheel(tmp_path: Path) -> tuple[list[str], Path]:
    """Build the wheel under ``tmp_path`` and unpack it: (its file names, the site dir).

    Skips outside a git checkout (the tracked files are what a wheel is built from).
    """
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    src = _tracked_tree(tmp_path / "src")
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                           str(tmp_path / "dist"), str(src)], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (wheel,) = (tmp_path / "dist").glob("gforce-*.whl")
    site = tmp_path / "site"
    with zipfile.ZipFile(wheel) as z:
        names = z.namelist()
        z.extractall(site)
    return names, site


def run_installed(site: Path, code: str, *args: str, **env: str) -> str:
    """The standard output of ``python -c code args`` importing gforce from ``site`` (the
    unpacked wheel), with ``env`` added to the environment; asserts that the gforce it ran
    is the installed copy, whose ``__file__`` the code must print first."""
    import os

    out = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True,
                         env=dict(os.environ, PYTHONPATH=str(site), **env), timeout=300,
                         cwd=site.parent, check=True).stdout
    assert out.startswith(str(site)), out                 # the installed copy, not the repo
    return out
