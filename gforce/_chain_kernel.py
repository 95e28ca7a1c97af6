"""The compiled chain kernel: :class:`gforce.chain.Chain`'s forward pass, Jacobians,
mass matrix and Newton-Euler pass in C, and the per-tick hand Jacobian of
:class:`gforce.grasp.GraspState`.

The C source (``_chain_kernel.c``, package data) does not depend on the chain:
every layout is sized at run time, so one library, built once per machine by
:mod:`gforce._cbuild` (component ``"chain"``, cached in
``<cache>/chain/<key>/``; a cached build loads without a compiler), serves
chains of any length.  Its functions are the NumPy path's algorithms term for
term (tests hold them equal to 1e-12): ``gfc_forward`` (joint exponentials,
their products and the spatial joint twists), ``gfc_inertias``, ``gfc_rnea``
and ``gfc_crba``; the control package's hand kernel is compiled from the same
source (:func:`c_source`), so a chain's dynamics exist once in C.

Why a fixed C kernel through :mod:`ctypes`: a 3R arm's four quantities (fk,
body Jacobian, mass matrix, bias forces) take about 0.3 us of C; each
Python-level call costs about 1 us around it (argument checks, one ctypes
call, the copy returned).  Generating C per chain structure could only shave
part of the 0.3 us and would cost a compilation (about a second) per new
chain; numba costs a JIT compilation per process and a heavier dependency for
the same call overhead; Pinocchio is a development dependency only.

Which engine a :class:`~gforce.chain.Chain` uses: ``"compiled"`` when the
library is available, else ``"numpy"`` (the reference implementation, always
there); :meth:`~gforce.chain.Chain.set_engine` and the environment variable
``GFORCE_CHAIN_ENGINE`` (``auto``, ``compiled`` or ``numpy``) choose.  When the
library cannot be built, one warning is logged (logger ``gforce._chain_kernel``)
and NumPy runs.
"""

from __future__ import annotations

import ctypes
import functools
import logging
import os
from importlib import resources
from typing import Any

import numpy as np

from . import _cbuild
from .errors import BackendError, ValidationError

__all__ = [
    "ABI",
    "ENGINES",
    "FORWARD",
    "SPACE",
    "MASS",
    "RNEA",
    "DDQ",
    "FTIP",
    "ChainKernel",
    "GraspKernel",
    "c_source",
    "default_engine",
    "joint_records",
    "library",
    "load_library",
    "out_buffer",
    "out_views",
    "pointers",
    "unavailable_reason",
]

log = logging.getLogger(__name__)

#: Version of the C interface (``gfc_abi``); part of the cache key.
ABI = 1
#: The engine names :meth:`gforce.chain.Chain.set_engine` accepts.
ENGINES = ("auto", "compiled", "numpy")
#: ``gfc_chain``'s ``what`` bits (see ``_chain_kernel.c``).
FORWARD, SPACE, MASS, RNEA, DDQ, FTIP = 1, 2, 4, 8, 16, 32
#: Doubles per joint record: S[6], LcR[9], Lcp[3], mass, Ic[9].
RECORD = 28

_COMPONENT = "chain"
_LIB = "libgforce_chain.so"
_C_FILE = "_chain_kernel.c"
_ENV = "GFORCE_CHAIN_ENGINE"

# the process' library: None until tried; then (lib, None) or (None, error message)
_loaded: tuple[ctypes.CDLL | None, str | None] | None = None


@functools.cache
def c_source() -> str:
    """The kernel's C source (the package file ``gforce/_chain_kernel.c``)."""
    return resources.files(__package__).joinpath(_C_FILE).read_text(encoding="utf-8")


def _check(lib: ctypes.CDLL) -> None:
    lib.gfc_abi.restype = ctypes.c_int
    if lib.gfc_abi() != ABI:
        raise OSError(f"chain kernel ABI {lib.gfc_abi()}, expected {ABI}")
    lib.gfc_chain.restype = ctypes.c_int
    lib.gfc_grasp.restype = None


def load_library(cache_dir: Any = None) -> tuple[ctypes.CDLL, _cbuild.BuildInfo]:
    """Build (or load from the cache) the kernel library: ``(library, build info)``.

    Raises :class:`~gforce.errors.CompilerUnavailable` when a build is needed
    and there is no working C compiler, a :class:`~gforce.errors.BackendError`
    when the build fails.
    """
    return _cbuild.build_library(c_source(), component=_COMPONENT, lib_name=_LIB, abi=ABI,
                                 cache_dir=cache_dir, check=_check,
                                 meta={"kernel": "gforce chain kernel"})


def library() -> ctypes.CDLL | None:
    """The process' kernel library, loaded on first use; None if it cannot be built.

    The first failure is logged once as a warning (the NumPy path then runs).
    """
    global _loaded
    if _loaded is None:
        try:
            lib, info = load_library()
            _loaded = (lib, None)
            log.debug("chain kernel: %s (%s)", info.library,
                      "compiled now" if info.compiled else "cached")
        except BackendError as exc:
            _loaded = (None, str(exc))
            log.warning("gforce: the compiled chain kernel is unavailable (%s); chains, "
                        "grasps and the hand dynamics run on the NumPy path", exc)
    return _loaded[0]


def unavailable_reason() -> str | None:
    """Why :func:`library` returned None (None if it did not, or was not tried)."""
    return None if _loaded is None else _loaded[1]


def default_engine() -> str:
    """The engine a new chain asks for: ``$GFORCE_CHAIN_ENGINE`` or ``"auto"``."""
    name = os.environ.get(_ENV, "auto").strip().lower() or "auto"
    if name not in ENGINES:
        raise ValidationError(_ENV, f"must be one of {', '.join(ENGINES)}, got {name!r}",
                              value=name)
    return name


def joint_records(S: np.ndarray, Lc: np.ndarray | None = None, masses: np.ndarray | None = None,
                  Ic: np.ndarray | None = None) -> np.ndarray:
    """The kernel's joint records (n, 28): ``S`` (n, 6) twists, and for the dynamics the
    home centre-of-mass frames ``Lc`` (n, 4, 4), ``masses`` (n,) kg and rotational
    inertias about the centres of mass ``Ic`` (n, 3, 3) kg m^2 in the ``Lc`` axes
    (zeros without them)."""
    n = S.shape[0]
    rec = np.zeros((n, RECORD))
    rec[:, :6] = S
    if Lc is not None:
        rec[:, 6:15] = Lc[:, :3, :3].reshape(n, 9)
        rec[:, 15:18] = Lc[:, :3, 3]
        rec[:, 18] = masses
        rec[:, 19:28] = Ic.reshape(n, 9)
    return rec


def pointers(*arrays: np.ndarray) -> ctypes.Array:
    """The addresses of ``arrays``' data as one C array of pointers: the kernels take
    their buffers so, since one ctypes argument costs less than several."""
    return (ctypes.c_void_p * len(arrays))(*(a.ctypes.data for a in arrays))


class ChainKernel:
    """One chain's structure and buffers, bound to ``gfc_chain`` (built once per chain).

    Views into its buffers: inputs ``q``, ``dq``, ``ddq``, ``gravity``, ``ftip``
    (``gravity_of``: a read-only array known to hold what ``gravity`` holds, or None);
    state ``T`` (n + 1, 4, 4) and ``xi`` (n, 6) (the spatial joint twists, the
    rows of ``J_s``); outputs ``g`` (4, 4), ``Jb`` (6, n), ``Js`` (6, n), ``M``
    (n, n), ``tau`` (n,).  :meth:`run` calls the kernel (no checks).
    """

    __slots__ = ("lib", "n", "shape", "ip", "dp", "ws", "inp", "out", "q", "dq", "ddq",
                 "gravity", "gravity_of", "ftip", "T", "xi", "g", "Jb", "Js", "M", "tau", "_fn",
                 "_ptrs")

    def __init__(self, lib: ctypes.CDLL, types: tuple[str, ...], home: np.ndarray,
                 records: np.ndarray) -> None:
        n = self.n = len(types)
        self.shape = (n,)
        self.lib = lib
        self.ip = np.array([n, *(1 if t == "R" else 0 for t in types)], dtype=np.intc)
        self.dp = np.ascontiguousarray(np.concatenate([home.ravel(), records.ravel()]))
        self.ws = np.zeros(1 + 16 * (n + 1) + 60 * n)
        self.inp = np.zeros(3 * n + 9)
        self.out = out_buffer(n)
        i = self.inp
        self.q, self.dq, self.ddq = i[:n], i[n:2 * n], i[2 * n:3 * n]
        self.gravity, self.ftip = i[3 * n:3 * n + 3], i[3 * n + 3:]
        self.gravity_of: np.ndarray | None = None
        self.T = self.ws[1:1 + 16 * (n + 1)].reshape(n + 1, 4, 4)
        self.xi = self.ws[1 + 16 * (n + 1):1 + 16 * (n + 1) + 6 * n].reshape(n, 6)
        self.g, self.Jb, self.Js, self.M, self.tau = out_views(self.out, n)
        self._fn = lib.gfc_chain
        self._ptrs = self.pointers(self.out)

    def pointers(self, out: np.ndarray) -> ctypes.Array:
        """The kernel's argument for results written to ``out`` (an :func:`out_buffer`)."""
        return pointers(self.ip, self.dp, self.ws, self.inp, out)

    def run(self, what: int, ptrs: ctypes.Array | None = None) -> int:
        """``gfc_chain`` on the inputs in place, into :attr:`out` (or the buffer of
        ``ptrs``, from :meth:`pointers`): 0, or 1 + the index of the first non-finite
        input among (q, dq, ddq, gravity, ftip)."""
        return self._fn(self._ptrs if ptrs is None else ptrs, what)


def out_buffer(n: int) -> np.ndarray:
    """A zeroed output buffer of ``gfc_chain`` for n joints: g, Jb, Js, M, tau."""
    return np.zeros(16 + 12 * n + n * n + n)


def out_views(out: np.ndarray, n: int) -> tuple[np.ndarray, ...]:
    """``(g (4, 4), Jb (6, n), Js (6, n), M (n, n), tau (n,))`` views of an output buffer."""
    a, b, c, d = 16, 16 + 6 * n, 16 + 12 * n, 16 + 12 * n + n * n
    return (out[:a].reshape(4, 4), out[a:b].reshape(6, n), out[b:c].reshape(6, n),
            out[c:d].reshape(n, n), out[d:d + n])


class GraspKernel:
    """The hand Jacobian of a grasp state in one ``gfc_grasp`` call.

    ``chains`` and ``bases`` (k, 4, 4): the fingers; ``joint_offsets``,
    ``row_offsets`` (k,): each finger's first column and first row of ``J_h``;
    ``rows``: the contact-frame twist rows (0-5 of ``(v, w)``) each contact
    keeps.  The per-tick buffers are the state's own (fixed addresses): ``q``
    (m,), ``Ginv`` (4, 4), ``C`` (k, 4, 4), ``tip`` (k, 4, 1) in; ``J`` (rows,
    m), ``Tlast`` (k, 4, 4), ``tipc`` (k, 3, 1) out.
    """

    __slots__ = ("ip", "dp", "ws", "_fn", "_ptrs")

    def __init__(self, lib: ctypes.CDLL, chains: list, bases: np.ndarray,
                 joint_offsets: list[int], row_offsets: list[int], rows: list[list[int]],
                 m: int, q: np.ndarray, Ginv: np.ndarray, C: np.ndarray, tip: np.ndarray,
                 J: np.ndarray, Tlast: np.ndarray, tipc: np.ndarray) -> None:
        k = len(chains)
        ip = [k, m]
        for i, ch in enumerate(chains):
            sel = list(rows[i]) + [0] * (6 - len(rows[i]))
            ip += [ch.n, joint_offsets[i], row_offsets[i], len(rows[i]), *sel]
        ip += [1 if t == "R" else 0 for ch in chains for t in ch.joint_types]
        self.ip = np.array(ip, dtype=np.intc)
        self.dp = np.ascontiguousarray(np.concatenate(
            [bases.ravel()] + [ch.twists.ravel() for ch in chains]))
        self.ws = np.zeros(6 * max(ch.n for ch in chains))
        for name, a in (("q", q), ("Ginv", Ginv), ("C", C), ("tip", tip), ("J", J),
                        ("Tlast", Tlast), ("tipc", tipc)):
            if a.dtype != np.float64 or not a.flags.c_contiguous:
                raise ValueError(f"grasp kernel: buffer {name} must be C-contiguous float64")
        self._fn = lib.gfc_grasp
        self._ptrs = pointers(self.ip, self.dp, q, Ginv, C, tip, self.ws, J, Tlast, tipc)

    def run(self) -> None:
        """Write ``J``, ``Tlast`` and ``tipc`` from the current ``q``, ``Ginv``, ``C``, ``tip``."""
        self._fn(self._ptrs)
