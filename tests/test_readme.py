"""Every number the README and the guides show as a command's output is what that
command prints: each ```console block is run and compared (tests/doc_blocks.py)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from doc_blocks import Command, blocks, console_commands, matches

CONSOLE = [(where, c) for where, text in blocks("console") for c in console_commands(text)]


def test_the_readme_shows_commands_with_their_output() -> None:
    assert sum(where.startswith("README") for where, _ in CONSOLE) >= 4


def test_console_reader_splits_commands_and_their_lines() -> None:
    block = "$ flexjoint design x\nverdict  ok\n$ flexjoint simulate y --after 6\n...\n"
    assert console_commands(block) == [
        Command(["design", "x"], "verdict  ok\n"),
        Command(["simulate", "y", "--after", "6"], "...\n"),
    ]
    assert matches("a ...\n...\nc 1.5...", "a b\nx\ny\nc 1.57")
    assert not matches("settling 5.55... s", "settling 5.56 s")


@pytest.mark.parametrize(("where", "command"), CONSOLE, ids=[w for w, _ in CONSOLE])
def test_console_block_prints_what_it_shows(where: str, command: Command, tmp_path: Path) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "flexjoint.cli", *command.args],
        cwd=tmp_path, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert matches(command.expected, done.stdout), f"{where}:\n{done.stdout}"
