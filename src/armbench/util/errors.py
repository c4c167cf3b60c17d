"""Exceptions raised by armbench. Each names the field, the value, and what is allowed."""

from __future__ import annotations


class ArmbenchError(Exception):
    """Base class of every error armbench raises on purpose."""


class ValidationError(ArmbenchError, ValueError):
    """A description (robot, controller, scenario, trajectory) is malformed.

    ``field`` is the dotted path of the offending entry, e.g. ``links[1].mass``.
    """

    def __init__(self, field: str, message: str):
        from armbench.util.text import elide

        self.field = field
        # one readable line however large the value it quotes (a 1e6-entry array)
        super().__init__(f"{elide(field, 200)}: {elide(message, 500)}")


class ControlError(ArmbenchError, RuntimeError):
    """A controller cannot produce a command during a run (e.g. a matrix it must invert is
    singular at the measured configuration). ``field`` names the setting that would avoid
    it (e.g. ``damping``)."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


class UnreachableError(ArmbenchError, ValueError):
    """An inverse-kinematics target (or a point of a Cartesian path) is outside the workspace."""


class SingularityWarning(UserWarning):
    """A configuration is near a kinematic singularity; results may be inaccurate."""


class DivergenceError(ArmbenchError, RuntimeError):
    """A simulation left its documented bounds; says when, where and by how much."""

    def __init__(
        self, t: float, joint: int, quantity: str, value: float, bound: float | None = None
    ):
        self.t, self.joint, self.quantity, self.value = t, joint, quantity, value
        lim = "" if bound is None else f" (bound {bound:g})"
        super().__init__(
            f"simulation diverged at t = {t:.6g} s: joint {joint} {quantity} = {value:g}{lim}"
        )


class IncompleteResultError(ValidationError):
    """A result folder was not completely written (interrupted, failed, or still being
    written): ``field`` is the folder. Reports over it are refused unless asked to go on
    (``armbench report --allow-incomplete``, ``load_run(..., allow_incomplete=True)``)."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, or a termination signal read as one
    (:func:`armbench.util.procs.terminate_as_interrupt`): ``signum`` is the signal (2 for
    SIGINT, 15 for SIGTERM); the command line exits ``128 + signum``. The message says
    what was left behind."""

    def __init__(self, message: str = "", signum: int = 2):
        self.signum = signum
        super().__init__(message)
