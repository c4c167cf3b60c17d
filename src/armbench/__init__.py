"""armbench: model robot arms, simulate them under closed-loop control, compare controllers."""

__version__ = "0.1.0"
