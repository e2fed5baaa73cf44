"""The interior update on several threads (``transient.parallel``,
``kernels.pipe_interiors_parallel``): the pipes' chunks, the choice of threads, and the
same results as on one thread to round-off. Each point is written by one chunk only, so
the two differ only where numba's parallel form of the loop fuses or orders a point's
floating-point operations otherwise than the serial form (measured: 2.8e-14 m on the
random grid below; ROUND_OFF allows 1e-9 m, a millionth of a millimetre)."""

from __future__ import annotations

import importlib.resources
from pathlib import Path

import numba
import numpy as np
import pytest

import hydronet
from hydronet.errors import InputError
from hydronet.transient import kernels as K
from hydronet.transient import parallel

ROUND_OFF = 1e-9  # m: heads and flows of the two forms agree to this



def _offsets(lengths) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)]).astype(np.int64)


def test_chunks_cover_every_pipe_once_in_order_with_even_shares():
    rng = np.random.default_rng(7)
    off = _offsets(rng.integers(3, 60, size=500))
    chunks = parallel.interior_chunks(off, 2)
    assert chunks[0] == 0 and chunks[-1] == 500
    assert np.all(np.diff(chunks) > 0)  # whole pipes, in order, none twice, none empty
    assert len(chunks) - 1 <= 2 * parallel.CHUNKS_PER_THREAD
    points = np.diff(off[chunks])
    # equal shares of the points, to within one pipe (at most 59 points) either side
    assert np.all(np.abs(points - off[-1] / (len(chunks) - 1)) <= 2 * 59)


def test_one_thread_or_one_pipe_has_no_chunks():
    off = _offsets([10, 20, 30])
    assert parallel.interior_chunks(off, 1).shape == (0,)
    assert parallel.interior_chunks(_offsets([1000]), 4).shape == (0,)


def test_thread_count_default_and_given():
    available = int(numba.config.NUMBA_NUM_THREADS)
    assert parallel.thread_count(None) == 1  # the measured default (transient.parallel)
    assert parallel.thread_count(1) == 1
    assert parallel.thread_count(available + 5) == available


@pytest.mark.parametrize("bad", [0, -2, 1.5, True, "2"])
def test_bad_threads_is_an_input_error(bad):
    with pytest.raises(InputError, match="threads"):
        parallel.check_threads(bad)
    net = hydronet.load(str(importlib.resources.files("hydronet.networks") / "Net1.inp"))
    with pytest.raises(InputError, match="threads"):
        hydronet.Transient(net, duration=1.0, threads=bad)


def test_parallel_kernel_equals_the_serial_one_to_round_off():
    rng = np.random.default_rng(3)
    off = _offsets(rng.integers(3, 40, size=300))
    n = int(off[-1])
    n_pipes = off.shape[0] - 1
    B, R = rng.uniform(50, 500, n_pipes), rng.uniform(0, 50, n_pipes)
    iB = 1.0 / B
    H, Q = rng.uniform(10, 90, n), rng.uniform(-0.2, 0.2, n)
    serial = [np.zeros(n), np.zeros(n), H.copy(), H.copy()]
    threaded = [np.zeros(n), np.zeros(n), H.copy(), H.copy()]
    K.pipe_interiors(off, B, iB, R, H, Q, *serial)
    K.pipe_interiors_parallel(parallel.interior_chunks(off, 2), off, B, iB, R, H, Q,
                              *threaded)
    for a, b in zip(serial, threaded, strict=True):
        assert np.max(np.abs(a - b)) <= ROUND_OFF
    assert np.count_nonzero(serial[0]) == n - 2 * n_pipes  # every interior point written


@pytest.mark.skipif(numba.config.NUMBA_NUM_THREADS < 2, reason="numba has one thread here")
def test_a_run_on_two_threads_gives_the_one_thread_results():
    path = Path(str(importlib.resources.files("hydronet.networks") / "Net3.inp"))
    net = hydronet.load(path)
    state = hydronet.steady(net)
    runs = {}
    for threads in (1, 2):
        sim = hydronet.Transient(net, dt=0.002, duration=4.0, steady_state=state,
                                 threads=threads)
        sim.trip_pump("335", at=0.5).close_valve("20", 0.5, 1.0)
        runs[threads] = sim.run()
    assert runs[1].stats["threads"] == 1 and runs[2].stats["threads"] == 2
    for name in ("head_max", "head_min"):
        assert np.max(np.abs(runs[1].envelope[name].to_numpy()
                             - runs[2].envelope[name].to_numpy())) <= ROUND_OFF
        assert np.max(np.abs(runs[1].points[name].to_numpy()
                             - runs[2].points[name].to_numpy())) <= ROUND_OFF
    assert np.max(np.abs(runs[1].head.to_numpy() - runs[2].head.to_numpy())) <= ROUND_OFF
