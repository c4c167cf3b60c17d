"""Text for terminals and JSON: docstrings as plain text (reStructuredText roles and
literals, ``:meth:`~a.b``, ````x````, ``**x**``, reduced to their words), one-line summaries
that end on a sentence, never mid-formula, and names and labels made safe to print
(:func:`terminal_safe`: control characters shown escaped, never sent raw), and long
values elided in the middle (:func:`elide`: an error line stays a line)."""

from __future__ import annotations

import re
import unicodedata

__all__ = ["elide", "markup_safe", "plain", "summary", "terminal_safe"]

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


# bidirectional overrides and isolates: they reorder what follows on the screen
_BIDI = frozenset("\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069\u200e\u200f")


def terminal_safe(text: object, keep: str = "\n\t") -> str:
    """``text`` with every control character (C0, DEL, C1: ESC of a terminal escape
    sequence, carriage return, backspace, bell...) and bidirectional override written as
    an escape (``\\x1b``, ``\\u202e``), so a label or a file's name cannot move the cursor,
    recolour or retitle the terminal. The characters in ``keep`` (line breaks and tabs of
    multi-line text) stay."""
    s = str(text)
    if s.isprintable():
        return s
    out = []
    for c in s:
        if c in keep:
            out.append(c)
        elif unicodedata.category(c) == "Cc" or c in _BIDI:
            n = ord(c)
            out.append(f"\\x{n:02x}" if n < 0x100 else f"\\u{n:04x}")
        else:
            out.append(c)
    return "".join(out)


def markup_safe(text: object, keep: str = "\n\t") -> str:
    """:func:`terminal_safe`, then rich's markup escaped (``[b]`` shown as written): what
    every table cell and line the command line prints goes through."""
    from rich.markup import escape

    return escape(terminal_safe(text, keep))


def elide(text: object, limit: int = 500) -> str:
    """``text`` at most about ``limit`` characters: a longer one keeps its start (two
    thirds) and its end (one third) around ``... (N characters left out) ...``, so an
    error that quotes a million-entry array still names its field and shows how the value
    begins and ends."""
    s = str(text)
    if len(s) <= limit:
        return s
    head, tail = (2 * limit) // 3, limit // 3
    return f"{s[:head]} ... ({len(s) - head - tail} characters left out) ... {s[len(s) - tail :]}"
