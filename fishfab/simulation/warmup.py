"""Compile the simulator's numba kernels into numba's on-disk cache ahead of their first use.

The fast path's kernels (fast.py, chain.py, actuator.py) and the reference's compiled right-hand side
are compiled on first use and cached on disk (numba's `cache=True`: `__pycache__` beside the sources,
or NUMBA_CACHE_DIR). A first `fishfab simulate` with an empty cache spends ~17 s compiling; the
Makefile's set-up runs this module once after installing, so that the first command a user types
loads compiled code instead (~2 s). Run it by hand after installing some other way:

    python -m fishfab.simulation.warmup

It compiles what the commands use: `simulate`'s single run (recording or not), the batch kernels of
`evaluate_batch` (one thread, and numba's thread pool), and the Radau reference's right-hand side,
each on a run of a few milliseconds. A cache that is already warm costs a load (~1–2 s).
"""

from __future__ import annotations

import sys
import time

#: Simulated time of each warm-up run [s]: enough for several fast-path steps and a pulse edge
#: (best_speed's step is 3.3 ms); the compiled code does not depend on it.
WARMUP_DURATION_S = 0.05


def kernel_dispatchers() -> list:
    """Return every numba dispatcher of the simulator's modules (fast, chain, actuator, parameters,
    reference), for counting compilations and cache loads (their `.stats`)."""
    from numba.core.registry import CPUDispatcher

    from . import actuator, chain, fast, parameters, reference

    out = []
    for mod in (fast, chain, actuator, parameters, reference):
        for name in sorted(vars(mod)):
            obj = getattr(mod, name)
            if isinstance(obj, CPUDispatcher) and obj.__module__ == mod.__name__:
                out.append(obj)
    return out


def cache_counts() -> tuple[int, int]:
    """Return (signatures loaded from numba's disk cache, signatures compiled) in this process so far."""
    hits = misses = 0
    for d in kernel_dispatchers():
        hits += sum(d.stats.cache_hits.values())
        misses += sum(d.stats.cache_misses.values())
    return hits, misses


def compile_kernels() -> dict[str, float]:
    """Compile (or load from numba's disk cache) every kernel the commands use; return the wall time
    [s] each group took, keyed by what it serves."""
    import numpy as np

    from ..designs import get_design
    from . import simulator

    design = get_design("best_speed")
    genes = np.array([design.genes(), get_design("best_energy").genes()])
    times: dict[str, float] = {}
    for label, job in (
        ("simulate", lambda: simulator.simulate(design, duration_s=WARMUP_DURATION_S)),
        ("simulate --plot", lambda: simulator.simulate(design, duration_s=WARMUP_DURATION_S, record=True)),
        ("batch, one thread", lambda: simulator.evaluate_batch(genes, WARMUP_DURATION_S, parallel=False)),
        ("batch, all cores", lambda: simulator.evaluate_batch(genes, WARMUP_DURATION_S, parallel=True)),
        ("reference", lambda: simulator.simulate(design, duration_s=WARMUP_DURATION_S, reference=True)),
    ):
        t0 = time.perf_counter()
        job()
        times[label] = time.perf_counter() - t0
    return times


def main(argv: list[str] | None = None) -> int:
    """Compile the kernels and print what it took; exit status 0."""
    if argv:
        print("usage: python -m fishfab.simulation.warmup (no arguments)", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    times = compile_kernels()
    hits, misses = cache_counts()
    parts = ", ".join(f"{k} {v:.1f} s" for k, v in times.items())
    state = f"compiled {misses} kernel signature(s)" if misses else "all loaded from the cache"
    print(f"fishfab: the simulator's kernels are in numba's cache ({state}, {hits} loaded) "
          f"in {time.perf_counter() - t0:.1f} s: {parts}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
