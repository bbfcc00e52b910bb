"""The step coefficients' Chebyshev sum compiles the same whoever calls it first.

numba compiles a callee with its caller's fast-math flags unless the callee sets
its own; the batch kernel compiles with ``contract`` (fused multiply-adds). The
sum is used by the batch kernel and, from Python, by the single run: if the batch
compiled it first, both read fused sums, else neither did, and a paper preset's
samples moved by 1e-12 rad with the order of compilation. The reference is the
same sum in numpy, one rounding per operation (no fused multiply-add).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import numba
    import numpy as np
    from flexjoint.sim.integrator import series_sum

    @numba.njit(fastmath={"contract", "arcp", "nsz"})
    def fast_caller(cheb, unscale, out):
        series_sum(cheb, unscale, 0.37, 0.1, 0.9, out)

    rng = np.random.default_rng(0)
    cheb, unscale = rng.normal(size=(12, 500)), rng.normal(size=500)
    out = np.empty(500)
    fast_caller(cheb, unscale, out)  # compiles the sum as a fast-math caller's callee
    series_sum(cheb, unscale, 0.37, 0.1, 0.9, out)  # the single run's call
    u = (2 * 0.37 - 0.1 - 0.9) / (0.9 - 0.1)
    ref, t_prev, t = cheb[0].copy(), 1.0, u
    for d in range(1, 12):
        ref = ref + t * cheb[d]
        t_prev, t = t, 2.0 * u * t - t_prev
    ref = ref * unscale
    print(int(np.array_equal(out, ref)), float(np.max(np.abs(out - ref))))
    """
)


def test_the_sum_is_not_fused_when_a_fast_math_kernel_compiles_it_first(tmp_path) -> None:
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)}  # a fresh cache: compiled here
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True,
                          env=env, timeout=300, check=True)  # fmt: skip
    equal, worst = done.stdout.split()
    assert equal == "1", f"the sum differs from one rounding per operation by {worst}"
