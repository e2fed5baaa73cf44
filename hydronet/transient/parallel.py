"""Whether the interior update runs on several threads, and how its pipes are shared out.

The interior points of the pipes (``kernels.pipe_interiors``) are independent of each
other within a step, so their update can run on numba's parallel threads: the pipes are
cut into chunks of about equal numbers of points (whole pipes, in order) and each chunk
is one iteration of a ``prange`` (``kernels.pipe_interiors_parallel``). Everything else in
the step (node closures, device clusters, pipe ends) stays on one thread.

The default (``threads=None``) is one thread, measured (``benchmarks/parallel_interiors.py``,
20 s runs, quiet 2-core machine, 2026-12-21): on BWSN-II (148,900 points, its 3,642 short
pipes lumped into 2,074 device clusters) two threads took 19.97 s against 16.59 s on one,
20 % slower (its step is mostly the serial cluster solves; why the second thread costs
more than it saves there was not measured: numba's OpenMP threads waiting between the
steps on a 2-vCPU machine are a likely cause); on ky10 (179,844 points, 172 a pipe) two threads took
5.57 s against 6.71 s, 17 % faster; Net3 (27,497 points) is the same either way (0.52 s
against 0.55 s). ``threads=n`` (n ≥ 2) asks for n threads (at most numba's
``NUMBA_NUM_THREADS``) and pays on grids whose interiors are most of the step. Only the
quasi-steady interior update has a parallel form; the unsteady friction and cavity
models' updates run on one thread.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import numba
import numpy as np

from hydronet.errors import InputError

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


def thread_count(threads: int | None) -> int:
    """How many threads the interior update uses for ``threads`` as given to a run (None:
    one, the measured default)."""
    if threads is None:
        return 1
    return min(int(threads), int(numba.config.NUMBA_NUM_THREADS))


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
