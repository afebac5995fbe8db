"""A griffe extension for the documentation build: kfjax's docstrings are Markdown with a few
Sphinx roles (``:func:`kfjax.loss```, ``:class:`~kfjax.io.data.ImuLog```, ``:mod:`._base```).
Rendered as Markdown those roles would show as literal text, so each one becomes a code span of
its target (``~`` keeps the last name only, as Sphinx does).  Nothing else is changed.

Loaded by ``mkdocs.yml`` (``extensions`` of the mkdocstrings python handler).
"""

from __future__ import annotations

import re

import griffe

_ROLE = re.compile(r":(?:func|class|mod|meth|data|attr|obj|exc|const|py:\w+):`(~?)([^`]+)`")


def plain_roles(text: str) -> str:
    """``:func:`~a.b.c``` -> ```c```, ``:class:`a.B``` -> ```a.B```."""

    def code(m: re.Match) -> str:
        target = m.group(2).strip()
        if m.group(1):
            target = target.rsplit(".", 1)[-1]
        return f"`{target}`"

    return _ROLE.sub(code, text)


class SphinxRolesToCode(griffe.Extension):
    """Rewrite the Sphinx roles of every docstring griffe loads."""

    def on_instance(self, *, obj, **kwargs) -> None:  # griffe >= 1
        if obj.docstring is not None:
            obj.docstring.value = plain_roles(obj.docstring.value)
