"""Compile a C source into a shared library once, cache it on disk, load it with ctypes.

The machinery shared by gforce's compiled components (the ``codegen``
force-allocation backend; any later one), standard library only:

* **cache key** (:func:`cache_key`): a SHA-256 of exactly what the library
  depends on -- the C source (which carries the structure's dimensions), the
  C interface version ``abi``, the compile flags (with any arguments in
  ``$CC``), the libraries linked, and the platform (OS, machine, pointer
  size).  Not the compiler: a cached library loads on a machine without one;
* **lookup first**: :func:`build_library` loads ``<root>/<key>/<lib>`` if it
  is there and passes ``check``; only on a miss does it look for a compiler,
  so "no compiler" can only be an error when something must be built;
* **build failures of every kind** are :class:`~gforce.errors.BackendError`
  subclasses: no compiler, or one that cannot be executed
  (:class:`~gforce.errors.CompilerUnavailable`); a non-zero exit, a timeout,
  or a library that does not load (:class:`BuildError`, with the compiler's
  command and the tail of its stderr) -- never a raw ``OSError`` or
  ``subprocess.TimeoutExpired``;
* **atomic entries**: a build happens in a temporary directory beside the
  entry, renamed into place when complete, so concurrent builders (threads,
  processes, users) never see a half-written library; the loser of a race
  uses the winner's entry; a corrupt entry is set aside and rebuilt;
* **permissions follow the umask**: directories and files are created with
  the usual ``0o777`` / ``0o666`` masked by the process' umask (no private
  ``0o700`` temporary directories), so with ``umask 027`` an entry is
  ``0o750`` / ``0o640`` and readable by the group, with ``umask 002`` a
  group can share one cache (``$GFORCE_CACHE_DIR`` on a group-owned directory).

Cache: ``<root>/<key>/`` holds the source, the library and ``build.json``;
``<root>`` is :func:`cache_root` of the component.

Compiler: ``$CC`` if set (it may carry arguments), else ``cc``, ``gcc`` or
``clang`` on ``PATH``.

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
import signal
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import BackendError, CompilerUnavailable

__all__ = [
    "DEFAULT_FLAGS",
    "DEFAULT_TIMEOUT",
    "BuildError",
    "BuildInfo",
    "build_library",
    "cache_key",
    "cache_root",
    "cached_entries",
    "compiler_command",
    "compiler_version",
    "find_compiler",
]

log = logging.getLogger(__name__)

#: Flags of every build: C99, optimised, position-independent shared library.
DEFAULT_FLAGS = ("-std=c99", "-O3", "-fPIC", "-shared", "-fno-math-errno")
#: Seconds a compilation may take before it is killed (:class:`BuildError`).
DEFAULT_TIMEOUT = 300.0
#: Characters of the compiler's output kept in an error message (its tail).
_TAIL = 2000

_INSTALL = "install one (Debian/Ubuntu: `apt-get install gcc`) or set CC"


class BuildError(BackendError):
    """The C compiler ran but produced no usable library.

    Attributes
    ----------
    command:
        The compile command (list of str).
    reason:
        ``"exit"`` (non-zero exit status), ``"timeout"`` or ``"load"`` (the
        library it wrote does not load).
    returncode:
        The compiler's exit status (None after a timeout or for ``"load"``).
    stderr:
        The tail of the compiler's diagnostic output.
    """

    def __init__(self, message: str, *, command: Sequence[str] = (), reason: str = "exit",
                 returncode: int | None = None, stderr: str = "") -> None:
        self.command = list(command)
        self.reason = reason
        self.returncode = returncode
        self.stderr = stderr
        super().__init__(message)


def _tail(text: str | bytes | None) -> str:
    if isinstance(text, bytes):
        text = text.decode(errors="replace")
    text = (text or "").strip()
    return text if len(text) <= _TAIL else "..." + text[-_TAIL:]


# -- compiler ---------------------------------------------------------------------------

def _cc_env() -> list[str]:
    """``$CC`` split like a shell (empty if unset)."""
    env = os.environ.get("CC", "").strip()
    if not env:
        return []
    try:
        return shlex.split(env)
    except ValueError as exc:
        raise CompilerUnavailable(f"$CC = {env!r} cannot be parsed ({exc}); set CC to a "
                                  f"compiler command (e.g. gcc) or unset it") from None


def compiler_command() -> list[str]:
    """The C compiler command, found on ``PATH`` but not run: ``$CC`` or ``cc``/``gcc``/``clang``.

    Raises :class:`~gforce.errors.CompilerUnavailable` if there is none.
    """
    cmd = _cc_env()
    if cmd:
        exe = shutil.which(cmd[0])
        if exe is None:
            raise CompilerUnavailable(
                f"a C compiler is needed to build this library: $CC = "
                f"{os.environ.get('CC', '')!r} is not an executable on PATH; set CC to a "
                f"working compiler (e.g. gcc) or unset it")
        return [exe, *cmd[1:]]
    found = next((c for c in ("cc", "gcc", "clang") if shutil.which(c)), None)
    if found is None:
        raise CompilerUnavailable(
            f"a C compiler is needed to build this library, and none of cc, gcc, clang is on "
            f"PATH: {_INSTALL}")
    return [shutil.which(found) or found]


_PROBES: dict[tuple[str, ...], str | None] = {}


def find_compiler() -> list[str]:
    """:func:`compiler_command`, checked by compiling and loading a probe library.

    The probe runs once per process and command.  Raises
    :class:`~gforce.errors.CompilerUnavailable` if there is no compiler or
    it cannot build a shared library.  (:func:`build_library` does not need
    this: its own build is the test.)
    """
    cmd = compiler_command()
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
    src = "#include <math.h>\ndouble gf_probe(double x) { return sqrt(x); }\n"
    with tempfile.TemporaryDirectory(prefix="gforce-cc-probe-") as tmp:
        try:
            path = _compile(cmd, src, Path(tmp), "probe.so", DEFAULT_FLAGS, ("-lm",), 120.0,
                            "probe")
            lib = ctypes.CDLL(str(path))
            lib.gf_probe.restype = ctypes.c_double
            lib.gf_probe.argtypes = [ctypes.c_double]
            if lib.gf_probe(4.0) != 2.0:
                return "the probe library computed a wrong result"
        except BackendError as exc:
            return str(exc)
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
        except (OSError, subprocess.SubprocessError, UnicodeDecodeError):
            out = ""
        _VERSIONS[key] = out.strip().splitlines()[0] if out.strip() else "unknown"
    return _VERSIONS[key]


# -- cache ------------------------------------------------------------------------------

def package_source(package: str, *files: str) -> str:
    """The C source made of ``files`` (package data of ``package``), joined in order: a
    component's shared kernels, then its own source."""
    root = resources.files(package)
    return "".join(root.joinpath(f).read_text(encoding="utf-8") for f in files)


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


def cache_key(source: str, *, abi: int, flags: Sequence[str] = DEFAULT_FLAGS,
              libs: Sequence[str] = ("-lm",)) -> str:
    """The cache key (24 hex digits) of the library built from ``source``.

    Hashes what the library depends on: ``abi``, ``flags`` and the arguments
    in ``$CC`` beyond the compiler itself, ``libs``, the platform (OS,
    machine, pointer size) and ``source``.  The compiler's path and version
    are *not* part of it: looking an entry up needs no compiler.
    """
    try:
        cc_args = _cc_env()[1:]
    except CompilerUnavailable:
        cc_args = [os.environ.get("CC", "")]
    h = hashlib.sha256()
    for part in (f"abi={abi}", " ".join(flags), " ".join(cc_args), " ".join(libs),
                 sys.platform, platform.machine(), str(struct.calcsize("P")), source):
        h.update(part.encode())
        h.update(b"\0")
    return h.hexdigest()[:24]


def cached_entries(component: str, cache_dir: str | os.PathLike | None = None) -> list[Path]:
    """The complete entries (directories with a ``build.json``) in a component's cache."""
    root = cache_root(component, cache_dir)
    try:
        return sorted(e for e in root.iterdir()
                      if not e.name.startswith(".") and (e / "build.json").is_file())
    except OSError:
        return []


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


def _compile(cmd: Sequence[str], source: str, where: Path, lib_name: str,
             flags: Sequence[str], libs: Sequence[str], timeout: float, component: str
             ) -> Path:
    """Compile ``source`` to ``where / lib_name``; every failure a BackendError subclass."""
    src = where / (Path(lib_name).stem + ".c")
    src.write_text(source, encoding="utf-8")
    out = where / lib_name
    argv = [*cmd, *flags, "-o", str(out), str(src), *libs]
    try:
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, start_new_session=os.name == "posix")
    except OSError as exc:   # not found, not executable, bad interpreter line, ...
        raise CompilerUnavailable(
            f"{component}: the C compiler {cmd[0]!r} cannot be executed ({exc}); "
            f"{_INSTALL}") from None
    try:
        stdout, stderr = proc.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        _kill(proc)
        stdout, stderr = proc.communicate()
        raise BuildError(
            f"{component}: the C compiler did not finish within {timeout:g} s and was killed "
            f"({' '.join(argv)}); its output: {_tail(stderr or stdout) or '(none)'}",
            command=argv, reason="timeout", stderr=_tail(stderr or stdout)) from None
    if proc.returncode != 0 or not out.is_file():
        err = _tail(stderr or stdout)
        raise BuildError(
            f"{component}: the C compiler failed ({' '.join(argv)}, exit {proc.returncode}): "
            f"{err or '(no output)'}", command=argv, reason="exit",
            returncode=proc.returncode, stderr=err)
    return out


def _kill(proc: subprocess.Popen) -> None:
    """Kill the compiler and the programs it started (its own session on POSIX)."""
    try:
        if os.name == "posix":
            os.killpg(proc.pid, signal.SIGKILL)
        else:  # pragma: no cover - Windows
            proc.kill()
    except OSError:
        pass


def build_library(source: str, *, component: str, lib_name: str, abi: int,
                  flags: Sequence[str] = DEFAULT_FLAGS, libs: Sequence[str] = ("-lm",),
                  cache_dir: str | os.PathLike | None = None,
                  check: Callable[[ctypes.CDLL], None] | None = None,
                  meta: Mapping[str, Any] | None = None,
                  timeout: float = DEFAULT_TIMEOUT) -> tuple[ctypes.CDLL, BuildInfo]:
    """The shared library compiled from ``source``: from the cache, or built now.

    ``component`` names the cache directory (:func:`cache_root`), ``lib_name``
    the library file, ``abi`` the version of the C interface (part of the
    key).  ``check(lib)`` raises :class:`OSError` if a loaded library is not
    the expected one (a cached entry failing it is set aside and rebuilt).
    ``meta`` is recorded in the entry's ``build.json``; ``timeout`` (s)
    bounds the compilation.

    A cached entry is loaded without looking for a compiler.  Raises
    :class:`~gforce.errors.CompilerUnavailable` (a build is needed and there
    is no compiler, or it cannot be executed), :class:`BuildError` (it
    failed, timed out, or wrote a library that does not load) or
    :class:`~gforce.errors.BackendError` (the cache directory is not writable).
    """
    key = cache_key(source, abi=abi, flags=flags, libs=libs)
    root = cache_root(component, cache_dir)
    final = root / key
    lib_path = final / lib_name
    if lib_path.exists():
        try:
            lib = _load(lib_path, check)
            built = json.loads((final / "build.json").read_text())
            log.debug("%s: loaded %s from the cache", component, lib_path)
            return lib, BuildInfo(key, lib_path, False, float(built["compile_time"]),
                                  str(built["compiler"]))
        except (OSError, ValueError, KeyError, TypeError) as exc:
            log.warning("%s: cache entry %s is unusable (%s); rebuilding", component, final,
                        exc)
            aside = root / f".{key}.broken-{os.getpid()}-{time.monotonic_ns()}"
            try:
                os.rename(final, aside)
                shutil.rmtree(aside, ignore_errors=True)
            except OSError:
                pass
    cmd = compiler_command()
    tmp = root / f".{key}.tmp-{os.getpid()}-{time.monotonic_ns()}"
    try:
        root.mkdir(parents=True, exist_ok=True)     # modes: 0o777 less the umask
        tmp.mkdir()
    except OSError as exc:
        raise BackendError(f"{component}: cannot create the cache directory {root} ({exc}); "
                           f"set GFORCE_CACHE_DIR or the cache_dir option to a writable "
                           f"directory") from None
    try:
        t0 = time.perf_counter()
        _compile(cmd, source, tmp, lib_name, flags, libs, timeout, component)
        elapsed = time.perf_counter() - t0
        compiler = f"{' '.join(cmd)} ({compiler_version(cmd)})"
        (tmp / "build.json").write_text(json.dumps(
            {**(meta or {}), "key": key, "compiler": compiler, "flags": list(flags),
             "libs": list(libs), "abi": abi, "compile_time": elapsed,
             "built": time.strftime("%Y-%m-%dT%H:%M:%S")}, indent=1))
        try:
            os.rename(tmp, final)
            log.info("%s: compiled %s in %.2f s", component, final, elapsed)
            compiled = True
        except OSError:
            # another builder won the race: use its (complete) entry
            shutil.rmtree(tmp, ignore_errors=True)
            compiled = False
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    try:
        lib = _load(lib_path, check)
    except OSError as exc:
        raise BuildError(f"{component}: the compiled library {lib_path} does not load: {exc}",
                         command=cmd, reason="load") from None
    return lib, BuildInfo(key, lib_path, compiled, elapsed, compiler)
