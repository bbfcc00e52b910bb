"""The examples of the README and of the guides, as the tests read them.

- A ```python block runs as written; a statement whose line ends in
  ``# prints: TEXT`` must print TEXT (``...`` stands for any text).
- A ```console block holds commands (``$ flexjoint ...``), each followed by lines
  of what it prints, compared in order with ``...`` standing for any lines or text.
"""

from __future__ import annotations

import ast
import doctest
import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted(p for p in (ROOT / "docs").rglob("*.md") if "figures" not in p.parts)]
PRINTS = re.compile(r"#\s*prints:\s*([^#]*?)\s*(?:#.*)?$")
_CHECKER = doctest.OutputChecker()
_FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE


def blocks(language: str) -> list[tuple[str, str]]:
    """``(where, text)`` of every fenced block of ``language``, in page order."""
    found = []
    for page in PAGES:
        text = page.read_text(encoding="utf-8")
        for i, block in enumerate(re.findall(rf"```{language}\n(.*?)```", text, flags=re.S)):
            found.append((f"{page.relative_to(ROOT)} block {i}", block))
    return found


def matches(expected: str, printed: str) -> bool:
    """doctest's comparison: ``...`` is any text, runs of white space are equal."""
    return _CHECKER.check_output(expected.strip() + "\n", printed.strip() + "\n", _FLAGS)


def stated_outputs(source: str) -> list[tuple[ast.Module, str | None]]:
    """The block's top-level statements, each with the output its ``# prints:`` states."""
    lines = source.splitlines()
    statements = []
    for node in ast.parse(source).body:
        comment = PRINTS.search(lines[(node.end_lineno or node.lineno) - 1])
        module = ast.Module(body=[node], type_ignores=[])
        statements.append((module, comment.group(1) if comment else None))
    return statements


@dataclass(frozen=True)
class Command:
    """One ``$ flexjoint ...`` line of a console block and the lines shown after it."""

    args: list[str]
    expected: str


def console_commands(block: str) -> list[Command]:
    commands: list[Command] = []
    for line in block.splitlines():
        if line.startswith("$ "):
            program, *args = line[2:].split()
            if program != "flexjoint":  # the tests run the package's command only
                raise ValueError(f"a console block runs {program!r}, not flexjoint: {line}")
            commands.append(Command(args, ""))
        elif commands:
            last = commands[-1]
            commands[-1] = Command(last.args, last.expected + line + "\n")
    return commands
