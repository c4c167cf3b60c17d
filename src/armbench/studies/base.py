"""What a study returns: labelled results, tables in a generic layout, and notes."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ..result import Result


@dataclass
class StudyResult:
    """name, title; results: label -> Result; tables: list of dicts with "title",
    "columns", "rows" (lists), "best" (per column "min", "max" or None); notes (text);
    figures: name -> path of figures written (filled by reports); extra: anything else."""

    name: str
    title: str
    results: dict[str, Result]
    tables: list[dict[str, Any]] = field(default_factory=list)
    notes: str = ""
    figures: dict[str, str] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def table(self, title_prefix: str) -> dict[str, Any]:
        for t in self.tables:
            if t["title"].startswith(title_prefix):
                return t
        raise KeyError(title_prefix)

    def to_text(self) -> str:
        """The tables as aligned plain text."""
        out = [self.title, ""]
        for t in self.tables:
            out.append(t["title"])
            cols = [str(c) for c in t["columns"]]
            rows = [[_fmt(v) for v in r] for r in t["rows"]]
            w = [
                max(len(c), *(len(r[i]) for r in rows)) if rows else len(c)
                for i, c in enumerate(cols)
            ]
            out.append("  ".join(c.ljust(w[i]) for i, c in enumerate(cols)))
            for r in rows:
                out.append("  ".join(v.ljust(w[i]) for i, v in enumerate(r)))
            out.append("")
        if self.notes:
            out.append(self.notes)
        return "\n".join(out)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        if v != v or v in (float("inf"), float("-inf")):
            return str(v)
        return f"{v:.4f}" if abs(v) < 1e4 else f"{v:.3g}"
    return str(v)
