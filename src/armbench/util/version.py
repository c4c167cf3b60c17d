"""The package version: the one literal (pyproject.toml reads it for the build)."""

__version__ = "0.2.0"
