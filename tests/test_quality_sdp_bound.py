"""Tests of gforce.quality.sdp_bound: the checked SDP certificate of the inscribed radius
of W' (Shor relaxation with products of the cone constraints), against independent CVXPY
ray-shooting SOCPs, and its floating-point check."""

from __future__ import annotations

import numpy as np
import pytest
from quality_helpers import RayShooter, random_grasp, random_task

from gforce.quality import mu_w
from gforce.quality.reachable import _ReachableSet
from gforce.quality.sdp_bound import LorentzSDP, lorentz_lift, lorentz_pairing


def _pauli_matrix(s):
    """sum_c s_c sigma_c with the Pauli basis (I, Z, X, Y), written out here."""
    t, x, y = s[0], s[1], s[2]
    w = s[3] if len(s) > 3 else 0.0
    return np.array([[t + x, y - 1j * w], [y + 1j * w, t - x]])


def test_lorentz_pairing_is_nonnegative_on_the_cones():
    """tr(Lambda (S(s) x S(t))) >= 0 for PSD Lambda and Lorentz vectors s, t; and it is
    the bilinear form s^T N t of lorentz_pairing."""
    rng = np.random.default_rng(40)
    for ma, mb in ((3, 3), (3, 4), (4, 4)):
        for _ in range(50):
            X = rng.normal(size=(4, 4)) + 1j * rng.normal(size=(4, 4)) * (max(ma, mb) > 3)
            lam = X @ X.conj().T
            s = rng.normal(size=ma)
            s[0] = np.linalg.norm(s[1:]) * (1 + rng.random())
            t = rng.normal(size=mb)
            t[0] = np.linalg.norm(t[1:]) * (1 + rng.random())
            direct = np.trace(lam @ np.kron(_pauli_matrix(s), _pauli_matrix(t))).real
            N = lorentz_pairing(lam, ma, mb)
            assert direct >= -1e-9 * np.linalg.norm(lam)
            assert s @ N @ t == pytest.approx(direct, rel=1e-10, abs=1e-10)


def test_lorentz_lift_conjugates_the_automorphism():
    rng = np.random.default_rng(41)
    for m in (2, 3):
        for _ in range(30):
            O = np.linalg.qr(rng.normal(size=(m, m)))[0]
            if m == 3 and np.linalg.det(O) < 0:
                assert lorentz_lift(O) is None          # no congruence in dimension 4
                O = -O
            U = lorentz_lift(O)
            s = rng.normal(size=m + 1)
            lhs = U @ _pauli_matrix(s) @ U.conj().T
            assert np.allclose(lhs, _pauli_matrix(np.r_[s[0], O @ s[1:]]), atol=1e-12)


@pytest.mark.parametrize("cones", ["polyhedral", "lorentz"])
def test_sdp_lower_bound_below_brute_force_on_random_grasps(cones):
    """The checked SDP certificate over all directions lies below every CVXPY ray and,
    on random grasps (a single minimising direction), within 2 % of them."""
    rng = np.random.default_rng(31)
    done = 0
    while done < 6:
        if cones == "polyhedral":
            planar = done % 2 == 0
            k = int(rng.integers(3, 5)) if planar else int(rng.integers(7, 11))
            g = random_grasp(rng, planar=planar, k=k,
                             models=None if planar else ["frictionless"] * k)
        else:
            k = int(rng.integers(3, 5))
            g = random_grasp(rng, planar=False, k=k,
                             models=[["point", "soft"][int(j)] for j in rng.integers(0, 2, k)])
        if not g.is_force_closure().is_closure:
            continue
        done += 1
        task = random_task(rng, g.d)
        sdp = LorentzSDP(_ReachableSet(g, "l2"), np.linalg.inv(task.A))
        cert = sdp.solve()
        assert cert is not None
        low = sdp.bound(cert)
        ray = RayShooter(g, task)
        U = rng.normal(size=(40, g.d))
        b = mu_w(g, task, with_cones=True, rtol=1e-3)
        ref = min(min(ray(u) for u in U), ray(b.worst_direction))
        assert low <= ref * (1 + 1e-6), (low, ref)
        assert low >= 0.98 * ref          # and it is tight on these grasps


def test_sdp_certificate_check_rejects_a_tampered_certificate():
    """The floating-point check is what certifies: raising lam, or a multiplier moved out
    of its cone and re-clipped, fails it."""
    from dataclasses import replace

    rng = np.random.default_rng(33)
    g = random_grasp(rng, planar=False, k=4, models=["point", "soft", "point", "soft"])
    sdp = LorentzSDP(_ReachableSet(g, "l2"), np.eye(6))
    cert = sdp.solve()
    assert cert is not None and sdp.check(cert) is not None
    assert sdp.check(replace(cert, lam=cert.lam * 1.05)) is None
    # the Lorentz-pair multipliers carry the bound: dropping them fails the check
    kept = tuple(blk for blk in cert.blocks if np.ndim(blk[2]) != 2)
    assert sdp.check(replace(cert, blocks=kept)) is None
