"""The compiled kernel of the batched closed forms (``_closed_kernel.c``), through ctypes.

Built once per machine by :mod:`gforce._cbuild` (component ``"quality"``, cached
beside the other kernels, keyed by the source, compiler and flags) and loaded from
there afterwards.  If no compiler is found or the build fails, :func:`kernel`
returns None, says why once (``logging``, warning level) and :mod:`.batched` keeps
its NumPy path -- the reference, which also serves every grasp the kernel flags.
``GFORCE_QUALITY_KERNEL=numpy`` turns the kernel off.
"""

from __future__ import annotations

import ctypes
import logging
import os
from importlib import resources

import numpy as np

from .. import _cbuild
from ..errors import BackendError

__all__ = ["closed_forms", "kernel"]

log = logging.getLogger(__name__)

_ABI = 2
_LIB = "libgforce_quality.so"
_STATE: dict = {}


def _source() -> str:
    return resources.files(__package__).joinpath("_closed_kernel.c").read_text()


def _check(cdll: ctypes.CDLL) -> None:
    cdll.gf_ck_abi.restype = ctypes.c_int
    if cdll.gf_ck_abi() != _ABI:
        raise OSError(f"closed-form kernel ABI {cdll.gf_ck_abi()}, expected {_ABI}")
    fn = cdll.gf_closed_forms
    fn.restype = ctypes.c_int
    fn.argtypes = [ctypes.c_int] * 4 + [ctypes.c_void_p] * 2 + [ctypes.c_int] * 2 + \
        [ctypes.c_void_p] * 7 + [ctypes.c_int]


def _build() -> ctypes.CDLL:
    lib, _ = _cbuild.build_library(_source(), component="quality", lib_name=_LIB, abi=_ABI,
                                   check=_check,
                                   meta={"kernel": "gforce closed-form quality kernel"})
    return lib


def kernel() -> ctypes.CDLL | None:
    """The loaded kernel, built on first use; None (said once) if it cannot be had."""
    if "lib" not in _STATE:
        _STATE["lib"] = None
        if os.environ.get("GFORCE_QUALITY_KERNEL", "").lower() == "numpy":
            return None
        try:
            _STATE["lib"] = _build()
        except (BackendError, OSError) as exc:   # any failure leaves the NumPy path
            log.warning("gforce.quality: the compiled closed-form kernel is unavailable "
                        "(%s); the NumPy path is used", exc)
    return _STATE["lib"]


def _ptr(a: np.ndarray | None) -> int | None:
    return None if a is None else a.ctypes.data


def closed_forms(Gs: np.ndarray, Js: np.ndarray, R: np.ndarray, C: np.ndarray,
                 A_inv: np.ndarray | None, Bt: np.ndarray | None, check: bool = False
                 ) -> tuple[np.ndarray | None, np.ndarray | None, np.ndarray] | None:
    """``(mu_t, mu_w, flagged)`` of the stack by the kernel, or None without it.

    ``Gs`` (N, d, n), ``Js`` (N, n, m) C-contiguous float64; ``R``, ``C`` (k, p) the
    finger blocks' rows and columns; ``A_inv`` the wrench task's ``A^{-1}`` and ``Bt``
    the twist task's ``B^T`` ((d, d), or None for a measure not asked).  ``flagged``
    holds the indices the kernel could not settle (their entries are unset).
    ``check``: the kernel also checks the stacks on its way through them -- every entry
    finite, ``J_h`` zero outside the blocks -- and None is returned if they are not
    (the caller then validates them itself).
    """
    lib = kernel()
    if lib is None:
        return None
    N, d, n = Gs.shape
    m = Js.shape[2]
    k, p = R.shape
    Ri = np.ascontiguousarray(R, dtype=np.intc)
    Ci = np.ascontiguousarray(C, dtype=np.intc)
    Aw = None if A_inv is None else np.ascontiguousarray(A_inv, dtype=float)
    Bc = None if Bt is None else np.ascontiguousarray(Bt, dtype=float)
    mt = None if Bt is None else np.empty(N)
    mw = None if A_inv is None else np.empty(N)
    flag = np.zeros(N, dtype=np.int8)
    nf = lib.gf_closed_forms(N, d, n, m, _ptr(Gs), _ptr(Js), k, p, _ptr(Ri), _ptr(Ci),
                             _ptr(Aw), _ptr(Bc), _ptr(mt), _ptr(mw), _ptr(flag), int(check))
    if nf < 0:
        return None
    return mt, mw, np.flatnonzero(flag)
