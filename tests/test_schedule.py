"""The shared task counter (sph_engine/schedule.py): every task taken exactly once, by however
many threads, in grabs of any size."""
import numba
import numpy as np
import pytest
from numba import njit, prange

from sph_engine.schedule import fetch_add


@njit(parallel=True)  # not cached: it inlines fetch_add from the engine (sph_engine/jit_cache.py)
def _take_all(ntask, chunk, threads, counter, taken, grabs):
    for t in prange(threads):
        while True:
            q = fetch_add(counter, 1, chunk)
            if q >= ntask:
                break
            grabs[t] += 1
            for k in range(q, min(q + chunk, ntask)):
                taken[t, k] += 1  # each thread its own row: no race in the check itself


@pytest.mark.parametrize("ntask, chunk", [(1, 1), (1000, 1), (1000, 7), (5, 64), (0, 3)])
def test_every_task_is_taken_once(ntask, chunk):
    threads = numba.get_num_threads()
    for _ in range(20):  # races, if any, show on some of the rounds
        counter = np.array([123, 0, -5], np.int64)  # its neighbours stay as they were
        taken = np.zeros((threads, ntask), np.int64)
        grabs = np.zeros(threads, np.int64)
        _take_all(ntask, chunk, threads, counter, taken, grabs)
        assert np.all(taken.sum(axis=0) == 1)
        assert grabs.sum() == -(-ntask // chunk)  # one grab per chunk that holds tasks
        assert counter[1] == chunk * (grabs.sum() + threads)  # and one empty-handed per thread
        assert counter[0] == 123 and counter[2] == -5


def test_fetch_add_returns_the_value_before():
    @njit
    def twice(c):
        return fetch_add(c, 0, 5), fetch_add(c, 0, -2), c[0]
    assert twice(np.array([10], np.int64)) == (10, 15, 13)
