"""Options every command shares, declared once (typer reads them from the annotations).
Imports typer only, so that ``armbench --help`` stays fast."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated

import typer

__all__ = ["DebugOpt", "PluginOpt", "QuietOpt", "use_plugins"]

QuietOpt = Annotated[bool, typer.Option("--quiet", "-q", help="Print nothing but errors.")]
DebugOpt = Annotated[bool, typer.Option("--debug", help="Show the full traceback on errors.")]
PluginOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--plugin",
        metavar="MODULE",
        help="Import this module first: an outside package's controllers, arms, events, "
        "studies and reference kinds register when it is imported; a batch's workers "
        "import it too. Repeatable.",
    ),
]


def use_plugins(modules: Sequence[str] | None) -> None:
    """Import the ``--plugin`` modules (:func:`armbench.util.plugins.require`: one that
    cannot be imported is one line naming the option and the module; a batch's workers
    import them too)."""
    if modules:
        from armbench.util.plugins import require

        for m in modules:
            require(m, "--plugin")
