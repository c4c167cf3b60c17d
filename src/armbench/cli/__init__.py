"""The command line: a thin face over the Python API (:mod:`~armbench.cli.main`, the batch
commands in :mod:`~armbench.cli.batch`)."""

from armbench.cli.main import app

__all__ = ["app"]
