"""Whether the interior update runs on several threads, and how its pipes are shared out.

The interior points of the pipes (``kernels.pipe_interiors``) are independent of each
other within a step, so their update can run on numba's parallel threads: the pipes are
cut into chunks of about equal numbers of points (whole pipes, in order) and each chunk
is one iteration of a ``prange`` (``kernels.pipe_interiors_parallel``). Everything else in
the step (node closures, device clusters, pipe ends) stays on one thread.

A parallel region costs a few microseconds a step to start and join its threads, so it
pays only on large grids: by default (``threads=None``) a run goes parallel from
PARALLEL_POINTS points on, with every thread numba has (``numba.config.NUMBA_NUM_THREADS``,
set by the environment variable of that name). ``threads=1`` keeps one thread; ``threads=n``
uses n threads whatever the size. ``benchmarks/parallel_interiors.py`` measures the
choice. Only the quasi-steady interior update has a parallel form; the unsteady friction
and cavity models' updates run on one thread.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numba
import numpy as np

from hydronet.errors import InputError

PARALLEL_POINTS = 50_000  # the automatic choice goes parallel from this many points
CHUNKS_PER_THREAD = 4  # chunks a thread takes on average (evens out pipes' lengths)


def check_threads(threads: int | None) -> int | None:
    """``threads`` as given to a run: None (automatic) or a positive int; else an
    InputError."""
    if threads is None:
        return None
    if isinstance(threads, bool) or not isinstance(threads, (int, np.integer)) or threads < 1:
        raise InputError(f"threads must be None (automatic) or a positive integer, "
                         f"got {threads!r}")
    return int(threads)


def thread_count(threads: int | None, n_points: int) -> int:
    """How many threads the interior update of a grid of ``n_points`` points uses."""
    available = int(numba.config.NUMBA_NUM_THREADS)
    if threads is None:
        return available if n_points >= PARALLEL_POINTS else 1
    return min(int(threads), available)


def interior_chunks(off: np.ndarray, n_threads: int) -> np.ndarray:
    """The pipes' chunks for ``n_threads`` threads: int64 array of each chunk's first pipe
    and then the number of pipes (``off``: each pipe's first point, then the number of
    points, as ``state.Pipes.off``). Empty for one thread (the serial update)."""
    n_pipes = off.shape[0] - 1
    if n_threads <= 1 or n_pipes < 2:
        return np.zeros(0, np.int64)
    n_chunks = min(n_pipes, n_threads * CHUNKS_PER_THREAD)
    targets = np.linspace(0, off[-1], n_chunks + 1)[1:-1]  # equal shares of the points
    cuts = np.searchsorted(off[:-1], targets)
    return np.unique(np.concatenate([[0], cuts, [n_pipes]])).astype(np.int64)


@contextmanager
def threads_in_use(n_threads: int) -> Iterator[None]:
    """numba's parallel regions use ``n_threads`` threads inside the block (the number
    it had is put back after; nothing changes for one thread)."""
    if n_threads <= 1:
        yield
        return
    before = numba.get_num_threads()
    numba.set_num_threads(n_threads)
    try:
        yield
    finally:
        numba.set_num_threads(before)
