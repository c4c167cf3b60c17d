"""Validation helpers shared by every layer (one argument order: the field first)."""

from __future__ import annotations

from typing import Any

from armbench.util.errors import ValidationError

__all__ = ["choice"]


def choice(field: str, value: Any, allowed: tuple[str, ...]) -> str:
    """``value`` if it is one of ``allowed``, else a ValidationError naming ``field`` and
    listing what is allowed."""
    if value not in allowed:
        raise ValidationError(
            field, f"must be one of {', '.join(map(repr, allowed))}, got {value!r}"
        )
    return value
