"""The compiled chain kernel (gforce._chain_kernel) against the NumPy path and Pinocchio.

* on random chains (1-7 joints, revolute and prismatic, with and without link
  inertias, with base offsets) every method of the compiled engine equals the
  NumPy engine to 1e-12 and Pinocchio to 1e-10; so does the one-call fast path
  ``Chain.kinematics`` and the grasp state's compiled hand Jacobian;
* without the library (no compiler and nothing cached, or a failing build) a
  chain runs on NumPy with results identical to the NumPy engine's, and the
  fallback is announced once;
* bad input raises the same gforce errors, with the same messages, on either engine.
"""

import copy
import logging
import pickle

import numpy as np
import pytest
from wheel_helpers import installed_wheel, run_installed

from gforce import _chain_kernel, lie
from gforce.chain import Chain, ChainKinematics, spatial_inertia
from gforce.errors import BackendUnavailable, NonFiniteError, ShapeError, ValidationError
from gforce.grasp import Grasp, GraspState
from gforce.interop import to_pinocchio
from gforce.models import four_finger_hand, three_finger_spatial, two_finger_planar

#: the tests that compare the engines need the library; the fallback tests do not
needs_kernel = pytest.mark.skipif(_chain_kernel.library() is None,
                                  reason="no C compiler and no cached chain kernel")

N_CHAINS = 64


# --------------------------------------------------------------------------- #
# Helpers                                                                      #
# --------------------------------------------------------------------------- #


def random_inertia(rng):
    A = rng.normal(size=(3, 3))
    return spatial_inertia(rng.uniform(0.2, 3.0), A @ A.T + 0.05 * np.eye(3),
                           0.3 * rng.normal(size=3))


def random_chain(rng, n, inertias=True, base=True):
    """A chain of n random joints; ``base``: everything moved by a random base pose."""
    types = "".join(rng.choice(["R", "P"], n))
    home = lie.exp_se3(rng.normal(size=6))
    L = np.array([lie.exp_se3(rng.normal(size=6)) for _ in range(n)])
    G = np.array([random_inertia(rng) for _ in range(n)])
    c = Chain.from_joints(types, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)), home)
    S = c.twists
    if base:
        g = lie.exp_se3(rng.normal(size=6) * [1, 1, 1, 2, 2, 2])
        S, home, L = (lie.adjoint(g) @ S.T).T, g @ home, g @ L
    return Chain(S, home, link_frames=L if inertias else None,
                 link_inertias=G if inertias else None)


def twin(chain, engine="numpy"):
    """The same chain on another engine (a deep copy keeps nothing of the first)."""
    return copy.deepcopy(chain).set_engine(engine)


def close(a, b, tol=1e-12):
    """Equal to ``tol`` relative to the larger entries of ``b`` (absolute below 1)."""
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape
    scale = max(1.0, float(np.max(np.abs(b))))
    err = float(np.max(np.abs(a - b)))
    assert err <= tol * scale, f"max difference {err:.3e} (scale {scale:.3g})"


def chains(seed=0):
    """N_CHAINS random chains: 1-7 joints, a third without inertias, most with a base."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(N_CHAINS):
        out.append((random_chain(rng, 1 + k % 7, inertias=k % 3 != 2, base=k % 4 != 3), rng))
    return out


def everything(c, q, dq, ddq, tau, F, grav):
    """Every q-dependent result of a chain's public API (the dynamics if it can)."""
    out = {"fk": c.fk(q), "J_body": c.jacobian(q), "J_space": c.jacobian(q, "space"),
           "link_poses": c.link_poses(q), "Jdot_body": c.jacobian_dot(q, dq),
           "Jdot_space": c.jacobian_dot(q, dq, "space")}
    if c.has_inertias:
        out.update(M=c.mass_matrix(q), N=c.bias_forces(q, dq), N_g=c.bias_forces(q, dq, grav),
                   tau=c.inverse_dynamics(q, dq, ddq, grav, F), tau0=c.inverse_dynamics(q, dq, ddq),
                   g_tau=c.gravity_torques(q, grav), ddq=c.forward_dynamics(q, dq, tau, grav, F),
                   K=c.kinetic_energy(q, dq), V=c.potential_energy(q, grav))
    k = c.kinematics(q, dq, grav)
    out.update(k_pose=k.pose.copy(), k_Js=k.J_space.copy(), k_Jb=k.J_body.copy())
    if c.has_inertias:
        out.update(k_M=k.M.copy(), k_N=k.N.copy())
    return out


# --------------------------------------------------------------------------- #
# Compiled == NumPy == Pinocchio                                               #
# --------------------------------------------------------------------------- #


@needs_kernel
def test_compiled_equals_numpy_on_random_chains():
    kinds, dyn, nodyn = set(), 0, 0
    for c, rng in chains(1):
        p = twin(c)
        assert c.engine == "compiled" and p.engine == "numpy"
        kinds.update(c.joint_types)
        dyn, nodyn = dyn + c.has_inertias, nodyn + (not c.has_inertias)
        for _ in range(3):
            q, dq, ddq, tau = rng.normal(size=(4, c.n)) * [[3], [2], [2], [5]]
            F, grav = rng.normal(size=6), rng.normal(size=3) * 5
            a, b = everything(c, q, dq, ddq, tau, F, grav), everything(p, q, dq, ddq, tau, F, grav)
            assert a.keys() == b.keys()
            for key in a:
                close(a[key], b[key])
    assert kinds == {"R", "P"} and dyn >= 40 and nodyn >= 20


@needs_kernel
def test_compiled_equals_pinocchio_on_random_chains():
    pin = pytest.importorskip("pinocchio")
    rng = np.random.default_rng(2)
    for c, _ in chains(3):
        # Pinocchio needs inertias: give an inertia-free chain's twin some (kinematics only)
        ref = c if c.has_inertias else Chain(
            c.twists, c.home, link_frames=np.array([np.eye(4)] * c.n),
            link_inertias=np.array([random_inertia(rng) for _ in range(c.n)]))
        model, fid = to_pinocchio(ref)
        data = model.createData()
        q, dq, ddq = rng.normal(size=(3, c.n))
        pin.framesForwardKinematics(model, data, q)
        close(c.fk(q), data.oMf[fid].homogeneous, 1e-10)
        Jb = np.reshape(pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL),
                        (6, c.n))
        close(c.jacobian(q), Jb, 1e-10)
        Js = np.reshape(pin.computeFrameJacobian(model, data, q, fid,
                                                 pin.ReferenceFrame.WORLD), (6, c.n))
        close(c.jacobian(q, "space"), Js, 1e-10)
        k = c.kinematics(q, dq)
        close(k.pose, data.oMf[fid].homogeneous, 1e-10)
        close(k.J_body, Jb, 1e-10)
        if not c.has_inertias:
            continue
        M = np.triu(np.reshape(pin.crba(model, data, q), (c.n, c.n)))
        M = M + np.triu(M, 1).T
        close(c.mass_matrix(q), M, 1e-10)
        close(k.M, M, 1e-10)
        nle = np.reshape(pin.nonLinearEffects(model, data, q, dq), (c.n,))
        close(c.bias_forces(q, dq), nle, 1e-10)
        close(k.N, nle, 1e-10)
        close(c.inverse_dynamics(q, dq, ddq), np.reshape(pin.rnea(model, data, q, dq, ddq),
                                                         (c.n,)), 1e-10)


@needs_kernel
def test_long_chains():
    """Chains of any length: the kernel sizes everything at run time."""
    rng = np.random.default_rng(4)
    for n in (12, 25):
        c = random_chain(rng, n)
        q, dq = 0.3 * rng.normal(size=(2, n))
        a, b = c.kinematics(q, dq), twin(c).kinematics(q, dq)
        for f in ("pose", "J_space", "J_body", "M", "N"):
            close(getattr(a, f), getattr(b, f))


@needs_kernel
def test_fast_path_reuses_its_buffers_and_leaves_the_cache_right():
    rng = np.random.default_rng(5)
    c = random_chain(rng, 4)
    q1, q2, dq = rng.normal(size=(3, 4))
    g1, M1 = c.fk(q1), c.mass_matrix(q1)
    k = c.kinematics(q2, dq)
    M, N = k.M, k.N
    assert c.kinematics(q1, dq, out=k) is k and k.M is M and k.N is N
    close(k.M, M1)
    assert c.kinematics(q1, out=k).N is None                  # no dq: no bias forces
    # the chain's own per-q results are untouched by the fast path
    close(c.fk(q1), g1)
    close(c.link_poses(q2), twin(c).link_poses(q2))
    close(c.mass_matrix(q1), M1)
    assert repr(k) == "ChainKinematics(n=4)"
    kin_only = random_chain(rng, 3, inertias=False)
    kk = kin_only.kinematics(np.zeros(3), np.zeros(3))
    assert kk.M is None and kk.N is None


@needs_kernel
def test_engine_choice(monkeypatch):
    rng = np.random.default_rng(6)
    c = random_chain(rng, 3)
    assert c.set_engine("numpy") is c and c.engine == "numpy"
    assert c.set_engine("auto").engine == "compiled"
    with pytest.raises(ValidationError, match="engine"):
        c.set_engine("fortran")
    monkeypatch.setenv("GFORCE_CHAIN_ENGINE", "numpy")
    assert random_chain(rng, 2).engine == "numpy"
    monkeypatch.setenv("GFORCE_CHAIN_ENGINE", "compiled")
    assert random_chain(rng, 2).engine == "compiled"
    monkeypatch.setenv("GFORCE_CHAIN_ENGINE", "gpu")
    with pytest.raises(ValidationError, match="GFORCE_CHAIN_ENGINE"):
        random_chain(rng, 2)


@needs_kernel
def test_pickle_and_copy_rebind_the_kernel():
    rng = np.random.default_rng(7)
    c = random_chain(rng, 5)
    q, dq = rng.normal(size=(2, 5))
    M, N = c.mass_matrix(q), c.bias_forces(q, dq)
    for d in (pickle.loads(pickle.dumps(c)), copy.deepcopy(c)):
        assert d.engine == "compiled" and d._engine is not c._engine
        np.testing.assert_array_equal(d.mass_matrix(q), M)
        np.testing.assert_array_equal(d.bias_forces(q, dq), N)


# --------------------------------------------------------------------------- #
# The grasp state's hand Jacobian                                              #
# --------------------------------------------------------------------------- #


def _grasps():
    h2 = two_finger_planar(mu=0.5)
    yield h2.grasp_at(0.47), [h2.configuration(t) for t in (0.4, 0.6, 0.8)]
    for h in (three_finger_spatial(), three_finger_spatial("box", 4), four_finger_hand()):
        g = Grasp.from_hand(h.hand, h.obj, h.contacts, h.q_nominal)
        rng = np.random.default_rng(8)
        ticks = [(h.q_nominal + 0.1 * rng.normal(size=h.hand.m),
                  h.obj.pose @ lie.exp_se3(0.02 * rng.normal(size=6))) for _ in range(3)]
        yield g, ticks


@needs_kernel
def test_grasp_state_compiled_equals_numpy():
    for g, ticks in _grasps():
        a = g.state()
        b = GraspState(g.structure, engine="numpy").update(g.q, g.obj.pose, touch_tol=None)
        assert a.engine == "compiled" and b.engine == "numpy"
        for q, pose in ticks:
            a.update(q, pose, touch_tol=None)
            b.update(q, pose, touch_tol=None)
            close(a.J_h, b.J_h)
            close(a.touch_gaps(), b.touch_gaps())
            close(a.fingertip_poses(), b.fingertip_poses())
        # a touch check that fails says the same on both
        q, pose = ticks[0]
        msgs = []
        for s in (a, b):
            with pytest.raises(ValidationError, match="finger") as info:
                s.update(q + 0.05, pose, touch_tol=1e-6)
            msgs.append(str(info.value))
        assert msgs[0] == msgs[1]
        with pytest.raises(ValidationError, match="engine"):
            GraspState(g.structure, engine="cuda")


@needs_kernel
def test_grasp_state_follows_its_fingers_engine():
    h = three_finger_spatial()
    for f in h.hand.fingers:
        f.chain.set_engine("numpy")
    try:
        g = Grasp.from_hand(h.hand, h.obj, h.contacts, h.q_nominal)
        assert g.state().engine == "numpy"
    finally:
        for f in h.hand.fingers:
            f.chain.set_engine("auto")


# --------------------------------------------------------------------------- #
# Without the library                                                          #
# --------------------------------------------------------------------------- #


@pytest.fixture
def no_kernel(tmp_path, monkeypatch):
    """A process whose chain kernel must be built (nothing cached) without a compiler."""
    monkeypatch.setenv("GFORCE_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setattr(_chain_kernel, "_loaded", None)
    return tmp_path


def test_without_a_compiler_numpy_runs_identically_and_says_so_once(no_kernel, caplog):
    rng = np.random.default_rng(9)
    with caplog.at_level(logging.WARNING, logger="gforce._chain_kernel"):
        made = [random_chain(rng, 1 + k % 7, inertias=k % 2 == 0) for k in range(8)]
        for c in made:
            assert c.engine == "numpy"
            q, dq, ddq, tau = rng.normal(size=(4, c.n))
            F, grav = rng.normal(size=6), rng.normal(size=3)
            ref = copy.deepcopy(c).set_engine("numpy")
            a, b = everything(c, q, dq, ddq, tau, F, grav), everything(ref, q, dq, ddq, tau, F,
                                                                        grav)
            for key in a:
                np.testing.assert_array_equal(a[key], b[key])      # the same code: identical
        h = three_finger_spatial()
        g = Grasp.from_hand(h.hand, h.obj, h.contacts, h.q_nominal)
        assert g.state().engine == "numpy"
    warnings = [r for r in caplog.records if r.name == "gforce._chain_kernel"]
    assert len(warnings) == 1 and warnings[0].levelno == logging.WARNING
    assert "NumPy" in warnings[0].getMessage() and "compiler" in warnings[0].getMessage()
    with pytest.raises(BackendUnavailable, match="chain kernel"):
        made[0].set_engine("compiled")
    assert made[0].engine == "numpy" and made[0].fk(np.zeros(made[0].n)).shape == (4, 4)


def test_a_failing_build_leaves_numpy_working(no_kernel, monkeypatch, caplog):
    bad = no_kernel / "badcc"
    bad.write_text("#!/bin/sh\necho 'cc: internal error' >&2\nexit 3\n")
    bad.chmod(0o755)
    monkeypatch.setenv("CC", str(bad))
    with caplog.at_level(logging.WARNING, logger="gforce._chain_kernel"):
        c = Chain.planar([1.0, 0.5], masses=[1.0, 1.0])
        c2 = Chain.planar([1.0, 0.5], masses=[1.0, 1.0])
    assert c.engine == c2.engine == "numpy"
    msgs = [r.getMessage() for r in caplog.records if r.name == "gforce._chain_kernel"]
    assert len(msgs) == 1 and "internal error" in msgs[0]
    np.testing.assert_allclose(c.mass_matrix([0.2, 0.3]),
                               twin(c).mass_matrix([0.2, 0.3]), rtol=0, atol=0)


@needs_kernel
def test_a_cached_kernel_loads_without_a_compiler(tmp_path, monkeypatch):
    monkeypatch.setenv("GFORCE_CACHE_DIR", str(tmp_path))
    _, info = _chain_kernel.load_library()                     # built with the compiler
    assert info.compiled and str(tmp_path) in str(info.library)
    monkeypatch.setenv("CC", "/nonexistent/cc")
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    monkeypatch.setattr(_chain_kernel, "_loaded", None)
    lib, info2 = _chain_kernel.load_library()
    assert not info2.compiled and info2.library == info.library and lib.gfc_abi() == 1
    assert Chain.planar([1.0]).engine == "compiled"


# --------------------------------------------------------------------------- #
# Bad input: the same errors on both engines                                   #
# --------------------------------------------------------------------------- #

BAD_CALLS = [
    ("fk", (np.zeros(2),), ShapeError),
    ("fk", (np.zeros((3, 1)),), ShapeError),
    ("fk", ([0.0, np.inf, 0.0],), NonFiniteError),
    ("fk", (np.array([0.0, 0.0, np.nan]),), NonFiniteError),
    ("jacobian", (np.zeros(3), "world"), ValidationError),
    ("jacobian", (np.array([np.nan, 0.0, 0.0]),), NonFiniteError),
    ("mass_matrix", (np.array([0.0, np.inf, 0.0]),), NonFiniteError),
    ("bias_forces", (np.zeros(3), np.array([0.0, 0.0, np.nan])), NonFiniteError),
    ("bias_forces", (np.zeros(3), np.zeros(3), (0.0, -9.81)), ShapeError),
    ("bias_forces", (np.zeros(3), np.zeros(3), (0.0, np.nan, 1.0)), NonFiniteError),
    ("inverse_dynamics", (np.zeros(3), np.zeros(3), np.zeros(4)), ShapeError),
    ("inverse_dynamics", (np.zeros(3), np.zeros(3), np.zeros(3), (0, 0, -9.81), np.zeros(3)),
     ShapeError),
    ("inverse_dynamics", (np.zeros(3), np.zeros(3), np.zeros(3), (0, 0, -9.81),
                          [0, 0, 0, 0, np.inf, 0]), NonFiniteError),
    ("forward_dynamics", (np.zeros(3), np.zeros(3), np.zeros(1)), ShapeError),
    ("gravity_torques", ([1.0, 2.0],), ShapeError),
    ("kinematics", (np.zeros(4),), ShapeError),
    ("kinematics", (np.array([np.nan, 0.0, 0.0]),), NonFiniteError),
    ("kinematics", (np.zeros(3), np.array([0.0, np.inf, 0.0])), NonFiniteError),
    ("kinematics", (np.zeros(3), [0.0, 1.0]), ShapeError),
    ("kinematics", (np.zeros(3), np.zeros(3), (0.0, 1.0)), ShapeError),
]


@pytest.mark.parametrize("method, args, exc", BAD_CALLS,
                         ids=[f"{m}-{i}" for i, (m, _, _) in enumerate(BAD_CALLS)])
@needs_kernel
def test_bad_input_raises_the_same_error_on_both_engines(method, args, exc):
    c = random_chain(np.random.default_rng(10), 3)
    errors = []
    for engine in ("compiled", "numpy"):
        c.set_engine(engine)
        with pytest.raises(exc) as info:
            getattr(c, method)(*args)
        errors.append((type(info.value), str(info.value), getattr(info.value, "index", None)))
    assert errors[0] == errors[1]
    c.set_engine("compiled")               # and the chain still computes afterwards
    close(c.mass_matrix(np.ones(3)), twin(c).mass_matrix(np.ones(3)))


@needs_kernel
def test_a_rejected_q_is_not_cached():
    c = random_chain(np.random.default_rng(11), 3)
    q = np.array([0.1, np.nan, 0.3])
    with pytest.raises(NonFiniteError):
        c.fk(q)
    q[1] = 0.2
    close(c.fk(q), twin(c).fk(q))


@needs_kernel
def test_fast_path_out_must_be_this_chains():
    rng = np.random.default_rng(12)
    a, b = random_chain(rng, 3), random_chain(rng, 3)
    ka = a.kinematics(np.zeros(3))
    for engine in ("compiled", "numpy"):
        b.set_engine(engine)
        with pytest.raises(ValidationError, match="out"):
            b.kinematics(np.zeros(3), out=ka)
        with pytest.raises(ValidationError, match="out"):
            b.kinematics(np.zeros(3), out=np.zeros(16))
    assert isinstance(ka, ChainKinematics)


# --------------------------------------------------------------------------- #
# Packaging                                                                    #
# --------------------------------------------------------------------------- #


@needs_kernel
@pytest.mark.slow
def test_the_built_wheel_ships_the_kernel_source(tmp_path):
    """A non-editable wheel contains _chain_kernel.c, and the installed copy compiles it."""
    names, site = installed_wheel(tmp_path)
    assert "gforce/_chain_kernel.c" in names
    code = ("import gforce.chain as c\n"
            "ch = c.Chain.planar([1.0, 1.0], masses=[1.0, 1.0])\n"
            "print(c.__file__, ch.engine, round(float(ch.mass_matrix([0.0, 0.0])[1, 1]), 9))\n")
    out = run_installed(site, code, GFORCE_CACHE_DIR=str(tmp_path / "cache")).split()
    assert out[1:] == ["compiled", str(round(1.0 / 3.0, 9))]
    assert any((tmp_path / "cache" / "chain").iterdir())
