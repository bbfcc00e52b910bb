"""Griffe extension of the docs site: Sphinx roles in docstrings as inline code.

The docstrings cross-reference with Sphinx roles (``:class:`~flexjoint.x.Y```),
which numpydoc readers and IDEs understand; mkdocstrings would print them
literally, so each becomes inline code of the name (the last part for ``~``).
"""

from __future__ import annotations

import re
from typing import Any

import griffe

ROLE = re.compile(r":(?:class|func|mod|meth|attr|data|exc|obj):`(~?)([^`]+)`")


def _code(match: re.Match[str]) -> str:
    tilde, target = match.groups()
    return f"`{target.rsplit('.', 1)[-1] if tilde else target}`"


class SphinxRoles(griffe.Extension):
    """Rewrite the roles of every docstring when Griffe loads an object."""

    def on_instance(self, *, obj: griffe.Object, **kwargs: Any) -> None:
        if obj.docstring is not None:
            obj.docstring.value = ROLE.sub(_code, obj.docstring.value)
