"""Environment steps per second of dlguard.vector.HighwayVectorEnv alone (copy=False):

    python python/bench/vector_step.py THREADS NUM_ENVS CALLS

Best of 3 rounds of CALLS ``step`` calls with random actions (resets by autoreset included); the
same loop as bench.py's ``vector_loop``.
"""

import sys
import time

import numpy as np

from dlguard.vector import HighwayVectorEnv


def main() -> None:
    threads, n, calls = (int(a) for a in sys.argv[1:4])
    venv = HighwayVectorEnv(n, threads=threads, copy=False)
    acts = np.random.default_rng(1).integers(0, 3, size=(calls, n), dtype=np.int64)
    best = 0.0
    for r in range(3):
        venv.reset(seed=r)
        t0 = time.perf_counter()
        for k in range(calls):
            venv.step(acts[k])
        best = max(best, calls * n / (time.perf_counter() - t0))
    print(f"HighwayVectorEnv({n}), {threads} thread(s): {best:,.0f} steps/s")


if __name__ == "__main__":
    main()
