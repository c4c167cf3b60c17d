"""Docstrings as plain text for terminals and JSON: reStructuredText roles and literals
(``:meth:`~a.b``, ````x````, ``**x**``) reduced to their words, and one-line summaries that
end on a sentence, never mid-formula."""

from __future__ import annotations

import re

__all__ = ["plain", "summary"]

_ROLE = re.compile(r":[a-z]+:`~?([^`<]*?)(?:\s*<[^>]*>)?`")
_LITERAL = re.compile(r"``([^`]*)``")
_ABBREV = re.compile(r"(\b(e\.g|i\.e|cf|Eqs?|Fig|vs|al|etc)\.|\b[A-Z]\.|\d\.)$")
_EMPH = re.compile(r"\*\*([^*]+)\*\*|`([^`]+)`")


def plain(text: str) -> str:
    """``text`` without reStructuredText markup: roles keep their target's last dotted part
    (``:meth:`~armbench.Robot.fk``` -> ``fk``), literals and emphasis their words; a
    ``::`` that opens a literal block becomes ``:``."""

    def role(m: re.Match[str]) -> str:
        target = m.group(1)
        return target.rsplit(".", 1)[-1] if m.group(0).find("~") >= 0 else target

    s = _ROLE.sub(role, text)
    s = _LITERAL.sub(r"\1", s)
    s = _EMPH.sub(lambda m: m.group(1) or m.group(2), s)
    return re.sub(r"(\S)::(\s|$)", r"\1:\2", s)


def summary(doc: str | None) -> str:
    """The first paragraph of ``doc`` as one plain line; when it runs over several
    sentences, the first sentence."""
    para = " ".join((doc or "").strip().split("\n\n")[0].split())
    para = plain(para)
    for m in re.finditer(r"(?<=[.!?])\s+(?=\S)", para):
        if not _ABBREV.search(para[: m.start()]):
            return para[: m.start()]
    return para
