"""``Scaling.prepare`` (the allocator's one scaling call per tick) against the scaling's
formulas written out in numpy: the same band, tolerance scale and scaled tick, bit for bit,
over lever arms 1 mm .. 10 m, point and soft contacts, magnitudes 1e-7 .. 1e6 N."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gforce.forces.problem import ForceProblem
from gforce.forces.scaling import BAND_BITS, Scaling
from gforce.grasp import Grasp


def _grasp(k: int, radius: float, model: str, seed: int) -> Grasp:
    rng = np.random.default_rng(seed)
    P = rng.normal(size=(k, 3))
    P /= np.linalg.norm(P, axis=1)[:, None]
    extra = {"gamma": 0.02 * radius} if model == "soft" else {}
    return Grasp.from_contacts(P * radius, P, model, mu=0.6, **extra)


def _row_col(p: ForceProblem) -> tuple[np.ndarray, np.ndarray]:
    """``E^-1`` (d,): 1 on force rows, ``1/L`` on moment rows; ``D`` (n,): 1, and ``L`` on
    soft fingers' torsional moments."""
    L = p.lever_arm
    row = np.ones(p.d)
    row[2 if p.planar else 3:] = 1.0 / L
    col = np.ones(p.n)
    for i, c in enumerate(p.cones):
        if c.dim == 4:                       # soft finger: its torsional moment
            col[p.offsets[i] + 3] = L
    return row, col


def _reference(p: ForceProblem, tick) -> tuple[int, float, float, dict]:
    """The module docstring's scaling, computed directly: ``a``, ``(j, F)``, ``S`` and
    ``G^ = E^-1 G D``, ``w^ = E^-1 w / F``, ``J^ = D J``, ``x^ = D^-1 x_ref / F``,
    ``tau0 / F``."""
    L = p.lever_arm
    row, col = _row_col(p)
    a = float(np.max(np.abs(tick.w * row)))
    if tick.x_ref is not None:
        a = max(a, float(np.max(np.abs(tick.x_ref / col))))
    floor = p.margin if p.f_min is None else max(p.margin, float(np.max(p.f_min)))
    a = max(a, floor)
    j = 0 if a == 0 else max(-127, min(127, (math.frexp(a)[1] - 1) // BAND_BITS))
    F = 2.0 ** (BAND_BITS * j)
    S = max(a, F) * max(1.0, L)
    scaled = {"G": tick.G * row[:, None] * col[None, :], "w": tick.w * row / F,
              "J_h": col[:, None] * tick.J_h, "tau0": tick.tau0 / F,
              "x_ref": None if tick.x_ref is None else tick.x_ref / col / F}
    return j, F, S, scaled


@pytest.mark.parametrize("radius", [1e-3, 0.02, 1.0, 10.0])
@pytest.mark.parametrize("model", ["point", "soft"])
@pytest.mark.parametrize("objective", ["track", "min_norm"])
def test_prepare_matches_the_formulas(radius: float, model: str, objective: str) -> None:
    g = _grasp(4, radius, model, seed=int(radius * 1000) + len(model))
    opts = {"squeeze": 2.0} if objective == "track" else {"f_min": 1e-3}
    p = ForceProblem.from_grasp(g, objective, **opts)
    sc = Scaling(p)
    rng = np.random.default_rng(7)
    bands = set()
    for _ in range(60):
        s = 10.0 ** rng.uniform(-7, 6)
        w = rng.normal(size=p.d) * s
        tau0 = rng.normal(size=p.m) if rng.integers(2) else None
        x_ref = (rng.normal(size=p.n) * s if objective == "track" and rng.integers(2)
                 else None)
        tick = p.tick(g.G, w, None, x_ref, tau0)
        stick, j, F, S = sc.prepare(tick)
        jr, Fr, Sr, ref = _reference(p, tick)
        assert (j, F, S) == (jr, Fr, Sr)
        assert (j, F) == sc.band(sc.magnitude(tick))
        assert S == sc.tolerance_scale(sc.magnitude(tick), F)
        for name, want in ref.items():
            got = getattr(stick, name)
            if want is None:
                assert got is None, name
            else:
                assert got.shape == want.shape and np.array_equal(got, want), name
        if sc.unit_geometry and F == 1.0:
            assert stick is tick                 # nothing scaled: the tick as given
        x = rng.normal(size=p.n)
        assert np.array_equal(sc.unscale_x(x, F), x * F * _row_col(p)[1])
        bands.add(j)
    assert len(bands) >= 3                       # the magnitudes span several bands


def test_zero_wrench_is_band_zero_with_unit_tolerance_scale() -> None:
    g = _grasp(3, 1.0, "point", 3)
    p = ForceProblem.from_grasp(g, "min_norm")
    tick = p.tick(g.G, np.zeros(6))
    stick, j, F, S = Scaling(p).prepare(tick)
    assert (j, F, S) == (0, 1.0, 1.0) and stick is tick
