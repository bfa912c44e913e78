"""Run independent simulation jobs in worker processes."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

T = TypeVar("T")
R = TypeVar("R")


def map_in_processes(fn: Callable[[T], R], items: Iterable[T], jobs: int) -> Iterator[R]:
    """`fn` over `items`, results in order, from `jobs` spawned worker processes (1: in this
    process). `fn` must be a module-level function. Spawned, not forked: no copied MuJoCo or
    onnxruntime state."""
    items = list(items)
    if jobs <= 1 or len(items) <= 1:
        yield from map(fn, items)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=min(jobs, len(items)), mp_context=ctx) as pool:
        yield from pool.map(fn, items)
