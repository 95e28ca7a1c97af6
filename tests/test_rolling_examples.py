"""The rolling example scripts run and write their plots into the given directory."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = {
    "rolling_sphere_plan.py": ["rolling_sphere_plan_plane.png", "rolling_sphere_plan_ball.png"],
    "rolling_reachability.py": ["rolling_reachability.png"],
}


@pytest.mark.parametrize("script", sorted(SCRIPTS))
def test_rolling_example_writes_its_plots(script, tmp_path):
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    env["MPLBACKEND"] = "Agg"
    proc = subprocess.run([sys.executable, str(ROOT / "examples" / script), str(tmp_path)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    for png in SCRIPTS[script]:
        f = tmp_path / png
        assert f.is_file() and f.stat().st_size > 10_000, png
        assert f.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
