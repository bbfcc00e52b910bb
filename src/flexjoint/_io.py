"""Reading the files a user hands the tool: scenarios, study manifests.

One reader for all of them: regular files only (a FIFO or a device is
refused before it is opened, so nothing hangs or reads forever), a size cap,
strict UTF-8 with the offset of the first bad byte, and TOML or JSON parsed
with a nesting cap. Every failure is a :class:`~flexjoint.errors.ParameterError`
with one printable line naming the file.
"""

from __future__ import annotations

import json
import os
import stat
import tomllib
from collections.abc import Callable
from pathlib import Path
from typing import Any

from .errors import ParameterError

MAX_FILE_BYTES = 1 << 20
"""Largest file read, bytes (1 MiB: a scenario is a few kB)."""
MAX_NESTING = 32
"""Deepest nesting of arrays and tables accepted."""


def quote(value: object) -> str:
    """``value`` as one printable line for a message: ``repr`` of strings and paths,
    with every non-printable character escaped."""
    text = repr(str(value)) if isinstance(value, str | Path) else str(value)
    return printable(text)


def printable(text: str) -> str:
    """``text`` with newlines, escapes and other non-printable characters escaped."""
    return "".join(ch if ch.isprintable() else repr(ch)[1:-1] for ch in text)


def read_text(path: Path, what: str, limit: int = MAX_FILE_BYTES) -> str:
    """The UTF-8 text of the regular file ``path`` (at most ``limit`` bytes).

    ``what`` names the file's role in messages (``"scenario file"``).
    """
    name = quote(str(path))
    try:
        info = os.stat(path)
    except OSError as exc:
        raise ParameterError(f"cannot read {what} {name}: {exc.strerror}") from None
    except ValueError:  # a NUL in the path, which no file system accepts
        raise ParameterError(f"{what} path {name} holds a NUL character") from None
    if not stat.S_ISREG(info.st_mode):
        raise ParameterError(f"{what} {name} is not a regular file")
    if info.st_size > limit:
        raise ParameterError(
            f"{what} {name} has {info.st_size} bytes, more than the {limit} a {what} may have"
        )
    try:
        with open(path, "rb") as handle:
            data = handle.read(limit + 1)
    except OSError as exc:
        raise ParameterError(f"cannot read {what} {name}: {exc.strerror}") from None
    if len(data) > limit:
        raise ParameterError(f"{what} {name} is larger than {limit} bytes")
    return decode(data, f"{what} {name}")


def decode(data: bytes, source: str) -> str:
    """``data`` as strict UTF-8, or an error naming ``source`` and the bad byte's offset."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ParameterError(
            f"{source} is not UTF-8 text: byte {exc.start} is 0x{data[exc.start]:02x}"
        ) from None


def parse_toml(text: str, source: str) -> dict[str, Any]:
    """Parsed TOML, with parser failures and excessive nesting as one-line errors."""
    data: dict[str, Any] = _parse(tomllib.loads, tomllib.TOMLDecodeError, "TOML", text, source)
    return data


def parse_json(text: str, source: str) -> Any:
    """Parsed JSON, with parser failures and excessive nesting as one-line errors."""
    return _parse(json.loads, json.JSONDecodeError, "JSON", text, source)


def _parse(
    loads: Callable[[str], Any], error: type[Exception], kind: str, text: str, source: str
) -> Any:
    try:
        data = loads(text)
    except error as exc:
        raise ParameterError(f"{source}: invalid {kind}: {printable(str(exc))}") from None
    except RecursionError:
        raise ParameterError(f"{source}: nested deeper than {MAX_NESTING} levels") from None
    _check_depth(data, source)
    return data


def _check_depth(data: object, source: str) -> None:
    stack = [(data, 0)]
    while stack:
        item, depth = stack.pop()
        if depth > MAX_NESTING:
            raise ParameterError(f"{source}: nested deeper than {MAX_NESTING} levels")
        if isinstance(item, dict):
            stack.extend((v, depth + 1) for v in item.values())
        elif isinstance(item, list):
            stack.extend((v, depth + 1) for v in item)
