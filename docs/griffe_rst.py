"""A griffe extension for the documentation build: kfjax's docstrings are Markdown with a few
Sphinx roles (``:func:`kfjax.loss```, ``:class:`~kfjax.io.data.ImuLog```, ``:mod:`._base```).
Rendered as Markdown those roles would show as literal text, so each one becomes a code span of
its target (``~`` keeps the last name only, as Sphinx does).  Module constants are documented the
Sphinx way, by ``#:`` comment lines right above the assignment; griffe reads only a string below
it, so an attribute without a docstring takes those comment lines as its docstring.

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


def comment_docstring(lines: list[str], lineno: int) -> str:
    """The ``#:`` comment lines right above line ``lineno`` (1-based) of ``lines``, joined."""
    out = []
    k = lineno - 2
    while k >= 0 and lines[k].lstrip().startswith("#:"):
        out.append(lines[k].lstrip()[2:].strip())
        k -= 1
    return " ".join(reversed(out))


class SphinxRolesToCode(griffe.Extension):
    """Rewrite the Sphinx roles of every docstring griffe loads; give ``#:``-commented attributes
    their comment as docstring."""

    def on_instance(self, *, obj, **kwargs) -> None:  # griffe >= 1
        if obj.docstring is None and getattr(obj, "is_attribute", False) and obj.lineno:
            try:
                text = comment_docstring(obj.parent.lines, obj.lineno) if obj.parent else ""
            except Exception:  # noqa: BLE001 - no source: leave it undocumented
                text = ""
            if text:
                obj.docstring = griffe.Docstring(text, lineno=obj.lineno, parent=obj)
        if obj.docstring is not None:
            obj.docstring.value = plain_roles(obj.docstring.value)
