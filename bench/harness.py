"""Timing harness shared by the benchmarks: median and p99 per operation,
and the ratio to a peer measured in the same process."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = ["Timing", "machine_probe", "measure", "measure_sequence", "print_table"]


@dataclass(frozen=True)
class Timing:
    """Per-call wall-clock statistics of one operation, in seconds."""

    name: str
    median: float
    p99: float
    n: int

    def ratio_to(self, peer: Timing) -> float:
        """How many times faster this is than ``peer`` (by median)."""
        return peer.median / self.median


def measure(name: str, fn: Callable[[], object], n: int = 2000, warmup: int = 50) -> Timing:
    """Time ``n`` calls of ``fn`` (after ``warmup`` untimed ones)."""
    for _ in range(warmup):
        fn()
    t = np.empty(n)
    clock = time.perf_counter
    for i in range(n):
        t0 = clock()
        fn()
        t[i] = clock() - t0
    return Timing(name, float(np.median(t)), float(np.percentile(t, 99)), n)


def measure_sequence(name: str, fn: Callable[[int], object], n: int, warmup: int = 20) -> Timing:
    """Time ``fn(i)`` for ``i = 0..n-1`` (a trajectory of ticks)."""
    for i in range(warmup):
        fn(i)
    t = np.empty(n)
    clock = time.perf_counter
    for i in range(n):
        t0 = clock()
        fn(i)
        t[i] = clock() - t0
    return Timing(name, float(np.median(t)), float(np.percentile(t, 99)), n)


def machine_probe() -> str:
    """How fast this machine is right now, for reading absolute figures: the median
    of a bare ``ctypes`` call (``labs``), of a 12-element ``numpy`` dot product and of
    a Python loop of 10^5 integer additions.  Shared or throttled hosts differ by
    2-4x in all three at once; the speed-ups against peers measured in the same
    run do not."""
    import ctypes
    import ctypes.util

    libc = ctypes.CDLL(ctypes.util.find_library("c"))
    labs = libc.labs
    labs.restype, labs.argtypes = ctypes.c_long, [ctypes.c_long]
    a = np.zeros(12)

    def loop() -> None:
        s = 0
        for i in range(100_000):
            s += i

    t_c = measure("ctypes", lambda: labs(3), n=20000, warmup=100).median
    t_np = measure("numpy", lambda: np.dot(a, a), n=20000, warmup=100).median
    t_py = measure("loop", loop, n=30, warmup=2).median
    return (f"machine probe: a ctypes call {t_c * 1e6:.2f} us, a numpy dot (12) "
            f"{t_np * 1e6:.2f} us, 10^5 Python additions {t_py * 1e3:.2f} ms")


def _us(s: float) -> str:
    return f"{s * 1e6:10.1f}"


def print_table(title: str, rows: list[tuple[Timing, Timing | None]]) -> None:
    """Print ``(ours, peer)`` rows: median and p99 in microseconds and the speed-up."""
    print(f"\n== {title}")
    print(f"{'operation':<34}{'median us':>10}{'p99 us':>10}   {'peer':<28}"
          f"{'median us':>10}{'p99 us':>10}{'speed-up':>10}")
    for ours, peer in rows:
        line = f"{ours.name:<34}{_us(ours.median)}{_us(ours.p99)}   "
        if peer is not None:
            line += (f"{peer.name:<28}{_us(peer.median)}{_us(peer.p99)}"
                     f"{ours.ratio_to(peer):9.3g}x")
        print(line)
