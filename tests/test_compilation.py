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
