"""Dynamic scheduling of a parallel loop's tasks: each thread takes the next task from a shared
counter (an atomic fetch-and-add) until none is left.

numba's OpenMP layer deals a `prange` statically, whatever the chunk size asked for, so a
thread that the operating system takes off its core (another process of the run, on a machine
with no core to spare) holds the whole loop back by the time it was away: the other thread
finishes its share and waits. With tasks taken from a counter, the thread that is running
takes the tasks of the one that is not, and a loop loses about half of that time instead of
all of it; the same counter evens out tasks of unequal size. Which thread runs a task does not
change what a task computes, so results stay the same bits on any number of threads wherever
the tasks write disjoint data (the pair-once loop's colours).

    counter = np.zeros(1, np.int64)
    for t in prange(threads):
        while True:
            q = fetch_add(counter, 0, 1)
            if q >= ntask:
                break
            ...task q...
"""
import os

from numba import njit, types
from numba.core import config
from numba.core import cgutils
from numba.extending import intrinsic

# (The loops that use these are compiled into numba's cache with them: after a change here, clear
# sph_engine/__pycache__, numba sees only its own file's changes.)
# Grabs from the counter per thread and loop (or colour): enough that a thread away for a while
# costs a small part of a loop, few enough that the counter's cache line is not fought over
# (one grab per pair-once block, a handful of particles in 2D, cost 13 % at 20k).
GRABS = 16
# DITCH_PAIR_SCHEDULE=static deals the pair loops' work out statically instead, as numba's
# prange does (to measure the difference; the sums are the same bits either way). The loops
# take it as an argument at every call (benchmarks/schedule_ab.py turns it in one process).
DYNAMIC = os.environ.get("DITCH_PAIR_SCHEDULE", "dynamic").strip().lower() != "static"


def _fetch_add_python(counter, index, value):
    """The same in plain Python, for NUMBA_DISABLE_JIT (numba's intrinsics have no Python form;
    with the JIT off a prange is a plain loop on one thread, so nothing races)."""
    before = int(counter[index])
    counter[index] = before + value
    return before


@intrinsic
def _fetch_add(typingctx, counter, index, value):
    """counter[index] += value, atomically; returns the value before. `counter`: a contiguous
    int64 array shared by the threads. Monotonic ordering is enough: the counter only hands out
    task numbers, and the tasks' results are read after the loop's barrier."""
    if not (isinstance(counter, types.Array) and counter.dtype == types.int64
            and counter.layout == "C" and counter.mutable
            and isinstance(index, types.Integer) and isinstance(value, types.Integer)):
        return None
    sig = types.int64(counter, types.intp, types.int64)

    def codegen(context, builder, signature, args):
        arr_t = signature.args[0]
        ary = context.make_array(arr_t)(context, builder, args[0])
        ptr = cgutils.get_item_pointer(context, builder, arr_t, ary, [args[1]])
        return builder.atomic_rmw("add", ptr, args[2], "monotonic")

    return sig, codegen


fetch_add = _fetch_add_python if config.DISABLE_JIT else _fetch_add


@njit(cache=True)
def take(counter, slot, chunk, t, dealt, threads, dynamic):
    """The first task of thread t's next run of `chunk` tasks: from the shared counter
    (dynamic), or dealt statically, run t + dealt * threads (dealt: the runs this thread had
    before; with chunk = ceil(ntask / threads), one contiguous share). >= ntask: none left."""
    if dynamic:
        return fetch_add(counter, slot, chunk)
    return (t + dealt * threads) * chunk
