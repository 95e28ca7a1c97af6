"""Compile a C source into a shared library once, cache it on disk, load it with ctypes.

The machinery shared by gforce's compiled components (the ``codegen``
force-allocation backend; any later one): find the system C compiler, key
a cache entry on what the library depends on, build into a temporary
directory renamed into place (so concurrent builders never see a half-written
library), set a corrupt entry aside and rebuild it, and load the result with
:mod:`ctypes` (standard library only).

Cache: ``<root>/<key>/`` holds the source, the library and ``build.json``;
``<root>`` is :func:`cache_root` of the component.

Compiler: ``$CC`` if set (it may carry arguments), else ``cc``, ``gcc`` or
``clang`` on ``PATH``; a real compile of a probe program is checked once per
process; without one :class:`~gforce.errors.CompilerUnavailable` says what
to install.

>>> import tempfile
>>> src = "double gf_twice(double x) { return 2.0 * x; }\\n"
>>> lib, info = build_library(src, component="doctest", lib_name="libtwice.so", abi=1,
...                           cache_dir=tempfile.mkdtemp())
>>> lib.gf_twice.restype = ctypes.c_double
>>> lib.gf_twice.argtypes = [ctypes.c_double]
>>> lib.gf_twice(1.5), info.compiled
(3.0, True)
"""

from __future__ import annotations

import ctypes
import hashlib
import json
import logging
import os
import platform
import shlex
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .errors import BackendError, CompilerUnavailable

__all__ = [
    "DEFAULT_FLAGS",
    "BuildInfo",
    "build_library",
    "cache_key",
    "cache_root",
    "compiler_version",
    "find_compiler",
]

log = logging.getLogger(__name__)

#: Flags of every build: C99, optimised, position-independent shared library.
DEFAULT_FLAGS = ("-std=c99", "-O3", "-fPIC", "-shared", "-fno-math-errno")

# -- compiler ---------------------------------------------------------------------------

_PROBES: dict[tuple[str, ...], str | None] = {}


def find_compiler() -> list[str]:
    """The C compiler command: ``$CC`` (split like a shell) or ``cc``/``gcc``/``clang``.

    Raises :class:`~gforce.errors.CompilerUnavailable` if none is found or if it
    cannot compile and link a probe shared library (checked once per process
    and command).
    """
    env = os.environ.get("CC", "").strip()
    if env:
        cmd = shlex.split(env)
        if shutil.which(cmd[0]) is None:
            raise CompilerUnavailable(
                f"the codegen backend needs a C compiler: $CC = {env!r} is not an executable "
                f"on PATH; set CC to a working compiler (e.g. gcc) or unset it")
    else:
        found = next((c for c in ("cc", "gcc", "clang") if shutil.which(c)), None)
        if found is None:
            raise CompilerUnavailable(
                "the codegen backend needs a C compiler, and none of cc, gcc, clang is on "
                "PATH: install one (Debian/Ubuntu: `apt-get install gcc`) or set CC; "
                "meanwhile use backend='clarabel'")
        cmd = [shutil.which(found) or found]
    key = tuple(cmd)
    if key not in _PROBES:
        _PROBES[key] = _probe(cmd)
    err = _PROBES[key]
    if err is not None:
        raise CompilerUnavailable(
            f"the C compiler {' '.join(cmd)!r} cannot build a shared library here: {err}; "
            f"install a working compiler (Debian/Ubuntu: `apt-get install gcc`) or set CC")
    return list(cmd)


def _probe(cmd: list[str]) -> str | None:
    with tempfile.TemporaryDirectory(prefix="gforce-cc-probe-") as tmp:
        src = Path(tmp, "probe.c")
        src.write_text("#include <math.h>\ndouble gf_probe(double x) { return sqrt(x); }\n")
        try:
            proc = subprocess.run([*cmd, *DEFAULT_FLAGS, "-o", str(Path(tmp, "probe.so")),
                                   str(src), "-lm"], capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.SubprocessError) as exc:
            return str(exc)
        if proc.returncode != 0 or not Path(tmp, "probe.so").exists():
            return (proc.stderr or proc.stdout).strip()[:500] or f"exit {proc.returncode}"
        try:
            lib = ctypes.CDLL(str(Path(tmp, "probe.so")))
            lib.gf_probe.restype = ctypes.c_double
            lib.gf_probe.argtypes = [ctypes.c_double]
            if lib.gf_probe(4.0) != 2.0:
                return "the probe library computed a wrong result"
        except OSError as exc:
            return f"the probe library does not load ({exc})"
    return None


_VERSIONS: dict[tuple[str, ...], str] = {}


def compiler_version(cmd: Sequence[str]) -> str:
    """The first line of ``cmd --version`` (``"unknown"`` if it says nothing), cached."""
    key = tuple(cmd)
    if key not in _VERSIONS:
        try:
            out = subprocess.run([*cmd, "--version"], capture_output=True, text=True,
                                 timeout=60).stdout
        except (OSError, subprocess.SubprocessError):
            out = ""
        _VERSIONS[key] = out.strip().splitlines()[0] if out.strip() else "unknown"
    return _VERSIONS[key]


# -- cache ------------------------------------------------------------------------------

def cache_root(component: str, cache_dir: str | os.PathLike | None = None) -> Path:
    """Directory that holds one sub-directory per compiled library of ``component``.

    ``cache_dir`` if given, else ``$GFORCE_CACHE_DIR/<component>``, else
    ``$XDG_CACHE_HOME/gforce/<component>`` (``~/.cache/gforce/<component>``).
    """
    if cache_dir is not None:
        return Path(cache_dir)
    env = os.environ.get("GFORCE_CACHE_DIR")
    if env:
        return Path(env) / component
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg else Path.home() / ".cache"
    return base / "gforce" / component


def cache_key(source: str, compiler: Sequence[str], *, abi: int,
              flags: Sequence[str] = DEFAULT_FLAGS) -> str:
    """The cache key (24 hex digits) of ``source`` built with ``compiler`` and ``flags``."""
    from . import __version__

    h = hashlib.sha256()
    for part in (f"abi={abi}", f"gforce={__version__}", " ".join(compiler),
                 compiler_version(compiler), " ".join(flags), sys.platform,
                 platform.machine(), source):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


@dataclass(frozen=True)
class BuildInfo:
    """Where a compiled library came from.

    Attributes
    ----------
    key:
        The cache key (:func:`cache_key`).
    library:
        Path of the shared library.
    compiled:
        True if this process compiled it, False if it was loaded from the cache.
    compile_time:
        Seconds the compilation took (when it was built, possibly by another process).
    compiler:
        The compiler command and version line.
    """

    key: str
    library: Path
    compiled: bool
    compile_time: float
    compiler: str


def _load(path: Path, check: Callable[[ctypes.CDLL], None] | None) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(path))
    if check is not None:
        check(lib)
    return lib


def build_library(source: str, *, component: str, lib_name: str, abi: int,
                  flags: Sequence[str] = DEFAULT_FLAGS, libs: Sequence[str] = ("-lm",),
                  cache_dir: str | os.PathLike | None = None,
                  check: Callable[[ctypes.CDLL], None] | None = None,
                  meta: Mapping[str, Any] | None = None) -> tuple[ctypes.CDLL, BuildInfo]:
    """The shared library compiled from ``source``, from the cache or built now.

    ``component`` names the cache directory (:func:`cache_root`), ``lib_name``
    the library file, ``abi`` the version of the C interface (part of the
    key).  ``check(lib)`` raises :class:`OSError` if a loaded library is not
    the expected one (a cached entry failing it is set aside and rebuilt).
    ``meta`` is recorded in the entry's ``build.json``.
    Raises :class:`~gforce.errors.CompilerUnavailable` or
    :class:`~gforce.errors.BackendError`.
    """
    cmd = find_compiler()
    key = cache_key(source, cmd, abi=abi, flags=flags)
    root = cache_root(component, cache_dir)
    final = root / key
    lib_path = final / lib_name
    compiler = f"{' '.join(cmd)} ({compiler_version(cmd)})"
    if lib_path.exists():
        try:
            lib = _load(lib_path, check)
            meta = json.loads((final / "build.json").read_text())
            log.debug("%s: loaded %s from the cache", component, lib_path)
            return lib, BuildInfo(key, lib_path, False, float(meta.get("compile_time", 0.0)),
                                  compiler)
        except (OSError, ValueError, KeyError) as exc:
            log.warning("%s: cache entry %s is unusable (%s); rebuilding", component, final,
                        exc)
            aside = root / f".{key}.broken-{os.getpid()}-{time.monotonic_ns()}"
            try:
                os.rename(final, aside)
                shutil.rmtree(aside, ignore_errors=True)
            except OSError:
                pass
    try:
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{key}.tmp-", dir=root))
    except OSError as exc:
        raise BackendError(f"{component}: cannot create the cache directory {root} ({exc}); "
                           f"set GFORCE_CACHE_DIR or the cache_dir option to a writable "
                           f"directory") from None
    try:
        src = tmp / (Path(lib_name).stem + ".c")
        src.write_text(source)
        t0 = time.perf_counter()
        proc = subprocess.run([*cmd, *flags, "-o", str(tmp / lib_name), str(src), *libs],
                              capture_output=True, text=True, timeout=600)
        elapsed = time.perf_counter() - t0
        if proc.returncode != 0:
            raise BackendError(f"{component}: the C compiler failed on the generated source "
                               f"({' '.join(cmd)}, exit {proc.returncode}): "
                               f"{(proc.stderr or proc.stdout).strip()[:2000]}")
        (tmp / "build.json").write_text(json.dumps(
            {**(meta or {}), "key": key, "compiler": compiler, "flags": list(flags), "abi": abi,
             "compile_time": elapsed, "built": time.strftime("%Y-%m-%dT%H:%M:%S")}, indent=1))
        try:
            os.rename(tmp, final)
            log.info("%s: compiled %s in %.2f s", component, final, elapsed)
            compiled = True
        except OSError:
            # another process won the race: use its (complete) entry
            shutil.rmtree(tmp, ignore_errors=True)
            compiled = False
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    try:
        lib = _load(lib_path, check)
    except OSError as exc:
        raise BackendError(f"{component}: the compiled library {lib_path} does not load: {exc}"
                           ) from None
    return lib, BuildInfo(key, lib_path, compiled, elapsed, compiler)
