"""Force closure (thesis Cor. 3.1): is ``G(K cap R(J_h)) = R^d``?

:func:`force_closure` decides it by convex programs on Clarabel with exact
cones, and returns a :class:`ForceClosure`: truthy (and ``.closed``) iff the
grasp is force closure, with the margin and the internal force that achieves
it, or -- when it is not -- a unit wrench direction no admissible contact
force can push along, **verified** by an independent solve of its support
function before it is returned.  :meth:`gforce.grasp.Grasp.force_closure` is
the same call as a method.

>>> from gforce.grasp import Grasp
>>> g = Grasp.from_contacts([[1, 0, 0], [-1, 0, 0]], [[1, 0, 0], [-1, 0, 0]], "soft",
...                         mu=0.5, gamma=0.1)
>>> fc = force_closure(g)                        # two soft fingers: closure
>>> bool(fc), fc.closed, round(fc.margin, 6)
(True, True, 0.5)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ._conic import Program, Support
from ._validate import as_real
from .cones import ConeStack, ContactCone
from .conic_forms import conic_form
from .errors import SolverError, ValidationError
from .subspaces import RANK_RTOL, null_basis, numerical_rank

if TYPE_CHECKING:
    from .grasp import Grasp

__all__ = ["ForceClosure", "force_closure"]


@dataclass(frozen=True, eq=False)
class ForceClosure:
    """Result of the force-closure test (Cor. 3.1): ``G(K cap R(J_h)) = R^d``?

    Attributes
    ----------
    closed:
        The answer: is the grasp force closure?  Also the truth value of the
        result (``is_closure`` is an alias of old).
    margin:
        The largest ``t`` such that some internal force ``x`` (``G x = 0``,
        ``x in R(J_h)``, ``sum f_n <= 1``) has every contact cone margin
        ``>= t`` (dimensionless: N of margin per N of total normal force; for
        contacts whose admissible forces are confined to a face of their cone,
        the margin is measured within that face).  ``> tol`` iff closure when
        ``G`` is onto the span of the admissible forces; 0 when it is not.
    certificate:
        When not closure: a unit wrench direction ``y`` (d,) with
        ``y . G x <= support`` for every admissible ``x`` with ``sum f_n <= 1``
        -- no admissible contact force can push the object along ``y``.
        None when closure.
    support:
        ``max {y . G x : x in K cap R(J_h), sum f_n <= 1}`` of the certificate,
        from an independent solve (``<= cert_tol``); None when closure.
    internal_force:
        (n,) the internal force achieving ``margin`` (zeros if none).
    rank:
        Rank of ``G`` on the span of ``K cap R(J_h)`` (``d`` is needed).
    faces:
        Per contact: ``"interior"`` (admissible forces reach the cone's
        interior), ``"boundary"`` (confined to a face: a ray, or a face of a
        product cone) or ``"zero"`` (``R(J_h)`` lets the contact transmit nothing).
    tol:
        The tolerance on ``margin`` used for the decision.
    """

    closed: bool
    margin: float
    certificate: np.ndarray | None
    support: float | None
    internal_force: np.ndarray
    rank: int
    d: int
    faces: tuple[str, ...]
    tol: float

    def __bool__(self) -> bool:
        return self.closed

    @property
    def is_closure(self) -> bool:
        """Alias of :attr:`closed` (the field's former name)."""
        return self.closed

    def check(self, grasp: Grasp, tol: float = 1e-6) -> ForceClosure:
        """Re-verify against ``grasp``; returns self or raises :class:`SolverError`.

        Closure: the internal force has ``G x = 0``, lies in ``R(J_h)`` and in
        every cone with margin ``>= margin - tol``.  Not closure: the
        certificate's support, solved again, is ``<= tol``.
        """
        if self.closed:
            x = self.internal_force
            S = grasp.structural_force_basis()
            res = max(float(np.abs(grasp.G @ x).max()), float(np.abs(S.T @ x).max(initial=0.0)))
            cones = ConeStack(grasp.cones)
            margins = cones.margins(x)
            interior = [i for i, f in enumerate(self.faces) if f == "interior"]
            worst = min((margins[i] for i in interior), default=self.margin)
            outside = np.flatnonzero(~cones.contains(x, tol)).tolist()
            if res > tol or worst < self.margin - tol or outside:
                raise SolverError(f"force-closure internal force fails its check (residual "
                                  f"{res:.3g}, margin {worst:.3g} vs {self.margin:.3g}, "
                                  f"outside the cones of contacts {outside})",
                                  solver="clarabel")
            return self
        h = _support(grasp, self.certificate)
        if not h <= tol:
            raise SolverError(f"force-closure certificate fails its check: support {h:.3g} > "
                              f"{tol:g}", solver="clarabel")
        return self


def _atoms(cones: Sequence[ContactCone]) -> list[tuple[str, np.ndarray, int]]:
    """The conic form's constraints as atoms: one per nonneg row, one per SOC block."""
    cf = conic_form(cones)
    out = []
    r0 = 0
    for kind, size in cf.blocks:
        rows = cf.A[r0:r0 + size]
        contact = int(cf.row_contact[r0])
        if kind == "nonneg":
            out.extend(("nonneg", rows[j:j + 1], contact) for j in range(size))
        else:
            out.append(("soc", rows, contact))
        r0 += size
    return out


def _admissible_rows(prog: Program, atoms: list, n: int, nv: int) -> None:
    """x in K (unshifted), on the first n of nv variables."""
    for kind, R, _ in atoms:
        A = np.zeros((R.shape[0], nv))
        A[:, :n] = -R
        prog.add(kind, A, 0.0)


def _support(grasp: Grasp, y: np.ndarray) -> float:
    """``max {y . G x : x in K, x in R(J_h), sum f_n <= 1}``, solved on its own."""
    n = grasp.n
    prog = Program(n)
    prog.add("zero", grasp.structural_force_basis().T, 0.0)
    budget = np.zeros((1, n))
    budget[0, _normals(grasp)] = 1.0
    prog.add("nonneg", budget, 1.0)
    _admissible_rows(prog, _atoms(grasp.cones), n, n)
    A, b, blocks, _ = prog.matrices()
    return Support(A, b, blocks)(grasp.G.T @ np.asarray(y, dtype=float))[0]


def _normals(grasp: Grasp) -> np.ndarray:
    o = grasp.offsets
    return np.array([o[i] + c.normal_index for i, c in enumerate(grasp.cones)], dtype=int)


def force_closure(grasp: Grasp, tol: float = 1e-7, cert_tol: float = 1e-6) -> ForceClosure:
    """Decide Cor. 3.1's ``G(K cap R(J_h)) = R^d`` by convex programs (Clarabel, exact cones).

    Let ``A = K cap R(J_h)`` (the admissible contact forces, a closed convex
    cone).  ``G(A) = R^d`` iff (i) ``G`` maps the span of ``A`` onto ``R^d``
    and (ii) some ``x`` in the relative interior of ``A`` has ``G x = 0``
    (if ``x0 in ri A`` and ``G x0 = 0``, any ``w = G z``, ``z in span A``, is
    ``G(x0 + eps z) / eps`` with ``x0 + eps z in A``; conversely
    ``G(ri A) = ri G(A) = R^d`` contains 0).  The relative interior is found
    first -- this is where the edge cases live:

    1. *Faces.* One SOCP maximises, for every cone constraint (a linear row
       or a second-order block of :func:`gforce.conic_forms.conic_form`), a capped
       slack ``tau <= 1`` (and, for second-order blocks, the capped bound
       ``sigma <= 1``) over ``A``.  The slacks are superadditive on the cone
       ``A``, so the optimum is 1 for every constraint that *can* be strict
       on ``A`` and 0 for the others, all at once.  A constraint that cannot
       be strict confines ``A`` to a face: a linear row becomes an equality;
       a second-order block becomes a ray (its point at the optimum gives the
       direction) or, if its bound is 0 too, zero.  This covers ``R(J_h)`` a
       proper subspace (a finger that can push only along some directions,
       or not at all), ``mu = 0`` point contacts (a ray) and product soft
       cones.  ``ri A`` is then "every remaining constraint strict" within
       the subspace ``L'`` cut out by ``R(J_h)`` and those equalities, and
       ``span A = L'``.
    2. *Rank.* If ``G`` restricted to ``L'`` is not onto, ``G(A)`` lies in a
       hyperplane: the certificate is a unit normal ``y`` of it
       (``y . G x = 0`` on ``A``) and the margin is reported as 0.
    3. *Margin.* Otherwise maximise ``t`` subject to ``G x = 0``, ``x in L'``,
       ``sum_i f_n,i <= 1`` and every strict-capable constraint holding for
       ``x - t e_n`` (contact by contact: ``x_i - t e_n in K_i``, the cone
       margin of :class:`~gforce.cones.ContactCone` is ``>= t``), rays with
       bound ``>= t``.  ``t* > tol`` iff (ii).  When ``t* <= tol``, the dual
       multiplier ``y`` of ``G x = 0`` satisfies ``y . G x <= t*`` on the
       normalised admissible set (from the dual's stationarity with the cone
       multipliers in ``K*``); it is non-zero because a relative-interior
       point of ``A`` exists.  It is normalised and **verified** by an
       independent solve of its support (``<= cert_tol``), else
       :class:`~gforce.errors.SolverError`.

    ``grasp`` supplies ``G``, ``J_h`` and the cones; contacts are unisense
    and friction finite, as the corollary assumes.
    """
    from .grasp import Grasp

    if not isinstance(grasp, Grasp):
        raise ValidationError("grasp", f"expected a Grasp, got {type(grasp).__name__}",
                              value=grasp)
    tol = as_real(tol, "tol", lo=0.0)
    cert_tol = as_real(cert_tol, "cert_tol", lo=0.0, lo_open=True)
    G = grasp.G
    d, n = G.shape
    k = grasp.n_contacts
    atoms = _atoms(grasp.cones)
    S = grasp.structural_force_basis()
    normals = _normals(grasp)
    e_n = np.zeros((k, n))
    e_n[np.arange(k), normals] = 1.0

    # -- 1. faces ---------------------------------------------------------
    na = len(atoms)
    soc_ids = [a for a, (kind, _, _) in enumerate(atoms) if kind == "soc"]
    ns = len(soc_ids)
    nv = n + na + ns
    prog = Program(nv)
    if S.shape[1]:
        A = np.zeros((S.shape[1], nv))
        A[:, :n] = S.T
        prog.add("zero", A, 0.0)
    caps = np.zeros((na + ns, nv))
    caps[:, n:] = np.eye(na + ns)
    prog.add("nonneg", caps, 1.0)                       # tau, sigma <= 1
    pos = np.zeros((na, nv))
    pos[:, n:n + na] = -np.eye(na)
    prog.add("nonneg", pos, 0.0)                        # tau >= 0
    for a, (kind, R, _) in enumerate(atoms):
        A = np.zeros((R.shape[0], nv))
        A[:, :n] = -R
        A[0, n + a] = 1.0                               # first row (the bound) minus tau
        prog.add(kind, A, 0.0)
    for j, a in enumerate(soc_ids):
        A = np.zeros((1, nv))
        A[0, :n] = -atoms[a][1][0]
        A[0, n + na + j] = 1.0                          # sigma <= bound
        prog.add("nonneg", A, 0.0)
    qv = np.zeros(nv)
    qv[n:] = -1.0
    v, _ = prog.solve(qv)
    x1 = v[:n]
    tau = v[n:n + na]
    sigma = dict(zip(soc_ids, v[n + na:], strict=True))
    state = []            # per atom: "strict", "ray", "zero"
    eq_rows = [S.T] if S.shape[1] else []
    for a, (kind, R, _) in enumerate(atoms):
        if tau[a] > 0.5:
            state.append("strict")
            continue
        if kind == "nonneg":
            state.append("zero")
            eq_rows.append(R)
            continue
        if sigma[a] > 0.5:
            u = float(R[0] @ x1)
            wv = R[1:] @ x1
            state.append("ray")
            eq_rows.append(R[1:] - np.outer(wv / u, R[0]))
        else:
            state.append("zero")
            eq_rows.append(R)
    faces = []
    for i in range(k):
        st = [state[a] for a, (_, _, c) in enumerate(atoms) if c == i]
        faces.append("interior" if all(s == "strict" for s in st)
                     else "zero" if all(s == "zero" for s in st) else "boundary")
    E = np.vstack(eq_rows) if eq_rows else np.zeros((0, n))
    BA = null_basis(E) if E.shape[0] else np.eye(n)

    # -- 2. rank ------------------------------------------------------------
    GB = G @ BA
    if BA.shape[1] == 0:
        rank = 0
        U = np.eye(d)
    else:
        U, s, _ = np.linalg.svd(GB, full_matrices=True)
        rank = numerical_rank(s, RANK_RTOL, GB.shape) if np.abs(GB).max() > 1e-12 else 0
    if rank < d:
        y = U[:, -1].copy()
        y = y * (1.0 if y[np.argmax(np.abs(y))] > 0 else -1.0)
        h = _support(grasp, y)
        if not h <= cert_tol:
            raise SolverError(f"force closure: the rank certificate fails its check "
                              f"(support {h:.3g})", solver="clarabel")
        return ForceClosure(False, 0.0, y, h, np.zeros(n), rank, d, tuple(faces), tol)

    # -- 3. margin ------------------------------------------------------------
    nv = n + 1
    prog = Program(nv)
    Ag = np.zeros((d, nv))
    Ag[:, :n] = G
    prog.add("zero", Ag, 0.0, tag="G")
    if E.shape[0]:
        Ae = np.zeros((E.shape[0], nv))
        Ae[:, :n] = E
        prog.add("zero", Ae, 0.0)
    Ab = np.zeros((1, nv))
    Ab[0, normals] = 1.0
    prog.add("nonneg", Ab, 1.0, tag="budget")
    for a, (kind, R, c) in enumerate(atoms):
        A = np.zeros((R.shape[0], nv))
        A[:, :n] = -R
        if state[a] == "strict":
            shift = R @ e_n[c]
            if kind == "nonneg" and shift[0] <= 0:
                shift = np.ones(1)
            A[:, n] = shift
        prog.add(kind, A, 0.0)
        if state[a] == "ray":
            Ar = np.zeros((1, nv))
            Ar[0, :n] = -R[0]
            c0 = float(R[0] @ e_n[c])
            Ar[0, n] = c0 if c0 > 0 else 1.0
            prog.add("nonneg", Ar, 0.0)
    qv = np.zeros(nv)
    qv[n] = -1.0
    v, duals = prog.solve(qv)
    t = float(v[n])
    # clean x onto span A = L': components the faces fix at zero (f_t of a mu = 0
    # contact, a contact that can transmit nothing) become exactly 0, not round-off.
    x = BA @ (BA.T @ v[:n])
    x[np.all(np.abs(BA) <= 1e-12, axis=1)] = 0.0
    if t > tol:
        return ForceClosure(True, t, None, None, x, rank, d, tuple(faces), tol)
    y = -duals["G"]
    ny = float(np.linalg.norm(y))
    if not ny > 1e-12:
        raise SolverError("force closure: the dual certificate vanished (numerically "
                          "degenerate grasp)", solver="clarabel")
    y = y / ny
    h = _support(grasp, y)
    if not h <= cert_tol:
        raise SolverError(f"force closure is numerically borderline: margin {t:.3g} <= tol "
                          f"{tol:g} but the certificate's support is {h:.3g} > {cert_tol:g}",
                          solver="clarabel")
    return ForceClosure(False, max(t, 0.0), y, h, x, rank, d, tuple(faces), tol)
