"""The compile notices: said once, before a kernel is built, and never for a loaded one."""

from __future__ import annotations

import logging

import numba
import pytest

from flexjoint.cli import main
from flexjoint.sim import kernel
from flexjoint.sim.compilation import TYPICAL_SECONDS, announce, needs_compiling


def test_a_fresh_dispatcher_needs_compiling_and_then_does_not() -> None:
    add_one = numba.njit(lambda x: x + 1)
    assert needs_compiling(add_one)
    add_one(1)
    assert not needs_compiling(add_one)


def test_anything_but_a_dispatcher_is_never_announced() -> None:
    assert not needs_compiling(len)


def test_announce_says_what_and_how_long(caplog: pytest.LogCaptureFixture) -> None:
    fresh = numba.njit(lambda x: 2 * x)
    with caplog.at_level(logging.INFO, logger="flexjoint"):
        assert announce(fresh, "batch")
        fresh(1)
        assert not announce(fresh, "batch")
    (record,) = caplog.records
    assert "compiling the batch kernel" in record.getMessage()
    assert "once" in record.getMessage()
    assert f"about {TYPICAL_SECONDS['batch']} s" in record.getMessage()


def test_the_command_line_prints_the_notice(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path
) -> None:  # type: ignore[no-untyped-def]
    """The kernel is compiled by now (earlier tests ran it), so its check is made to
    answer 'not compiled': the line must reach stderr, prefixed, once."""
    target = kernel.KERNELS[1]
    monkeypatch.setattr("flexjoint.sim.compilation.needs_compiling", lambda d: d is target)
    assert main(["simulate", "paper-position", "--out", str(tmp_path / "o")]) == 0
    err = capsys.readouterr().err
    assert err.count("flexjoint: compiling the single-run kernel: once on this machine") == 1


@pytest.mark.parametrize(
    "argv",
    [["--help"], ["scenarios"], ["design", "paper-position"], ["design", "tracking-observer"]],
    ids=["help", "scenarios", "design", "design-observer"],
)
def test_commands_that_compute_no_run_load_no_compiled_kernels(argv: list[str]) -> None:
    # issue: --help, scenarios and design import no compiled kernels (nor numba), so they
    # answer at once on a fresh machine; checked in a fresh interpreter
    import subprocess
    import sys

    code = (
        "import sys\nfrom flexjoint.cli import main\n"
        f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
        "print('numba' in sys.modules, any(m.startswith('flexjoint.sim') for m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True)
    assert done.stdout.strip().splitlines()[-1] == "False False"


def _eight_lane_product(C, V, out):  # type: ignore[no-untyped-def]
    """The batch kernel's pattern: eight lanes in eight named accumulators."""
    for r in range(C.shape[0]):
        a0, a1, a2, a3 = out[r, 0], out[r, 1], out[r, 2], out[r, 3]
        a4, a5, a6, a7 = out[r, 4], out[r, 5], out[r, 6], out[r, 7]
        for c in range(C.shape[1]):
            a0 += C[r, c, 0] * V[c, 0]
            a1 += C[r, c, 1] * V[c, 1]
            a2 += C[r, c, 2] * V[c, 2]
            a3 += C[r, c, 3] * V[c, 3]
            a4 += C[r, c, 4] * V[c, 4]
            a5 += C[r, c, 5] * V[c, 5]
            a6 += C[r, c, 6] * V[c, 6]
            a7 += C[r, c, 7] * V[c, 7]
        out[r, 0], out[r, 1], out[r, 2], out[r, 3] = a0, a1, a2, a3
        out[r, 4], out[r, 5], out[r, 6], out[r, 7] = a4, a5, a6, a7


def _packed_operations(vectorised: bool) -> int:
    """Vector arithmetic on doubles in the optimised LLVM IR of a fresh compile of the
    pattern (``fmul``/``fadd`` on ``<N x double>``, or a vector ``fma``/``fmuladd``): the
    IR names no instruction set, so this holds on x86-64 (AVX or SSE2) and AArch64 alike."""
    import re

    import numpy as np

    from flexjoint.sim.compilation import superword_vectorisation

    fn = numba.njit(cache=False, fastmath={"contract"})(_eight_lane_product)
    args = (np.ones((3, 4, 8)), np.ones((4, 8)), np.zeros((3, 8)))
    if vectorised:
        with superword_vectorisation():
            fn(*args)
    else:
        fn(*args)
    np.testing.assert_array_equal(args[2], 4.0)  # the same numbers either way
    ir = fn.inspect_llvm(fn.signatures[0])
    arithmetic = re.findall(r"= (?:fmul|fadd)(?: \w+)* <\d+ x double>", ir)
    fused = re.findall(r"@llvm\.(?:fma|fmuladd)\.v\d+f64\(", ir)
    return len(arithmetic) + len(fused)


def test_the_superword_vectoriser_is_on_inside_the_block_only() -> None:
    """numba reads the setting when it optimises; the block restores it, also on error.
    The batch kernel's lane pattern is packed into vector instructions inside it and
    left scalar outside (what the 1.5x of bench_montecarlo.py rests on)."""
    from numba.core import config

    from flexjoint.sim.compilation import superword_vectorisation

    before = config.SLP_VECTORIZE
    with pytest.raises(RuntimeError), superword_vectorisation():
        assert config.SLP_VECTORIZE == 1
        raise RuntimeError
    assert before == config.SLP_VECTORIZE
    assert _packed_operations(vectorised=True) > 0
    if before == 0:  # numba's default (NUMBA_SLP_VECTORIZE unset)
        assert _packed_operations(vectorised=False) == 0
