"""Benchmarks: how much two processes can gain over one on this machine (its vCPUs may not
give twice the work of one), printed beside every parallel speed-up the benchmarks measure."""

from __future__ import annotations

import time


def _spin(n: int) -> int:
    total = 0
    for i in range(n):
        total += i * i
    return total


def machine_parallel_ceiling(n: int = 15_000_000) -> float:
    """Speed-up of 2 processes over 1 on pure CPU-bound Python."""
    import multiprocessing as mp

    start = time.perf_counter()
    _spin(n)
    _spin(n)
    serial = time.perf_counter() - start
    with mp.get_context("spawn").Pool(2) as pool:
        pool.map(_spin, [1, 1])  # start the workers before timing
        start = time.perf_counter()
        pool.map(_spin, [n, n])
        parallel = time.perf_counter() - start
    return serial / parallel
