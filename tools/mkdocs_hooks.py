"""MkDocs hooks of the documentation site (see mkdocs.yml).

The docstrings are written for Sphinx-style readers too: ``:func:`name``` and ``:class:`~pkg.Name```.
mkdocstrings renders the role's name as text in front of the code span; this hook drops it (and the
leading ``~pkg.`` of a shortened name), so the API reference reads as plain code.
"""
from __future__ import annotations

import re

_ROLE = re.compile(r":(?:func|class|mod|meth|data|attr|exc|obj):(<code>)(~(?:[\w]+\.)*)?")


def on_page_content(html: str, **kwargs) -> str:
    return _ROLE.sub(r"\1", html)
