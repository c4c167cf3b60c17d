"""``python -m armbench.cli``: the command line."""

from armbench.cli.main import app

app()
