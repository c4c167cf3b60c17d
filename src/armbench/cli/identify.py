"""``armbench identify LOG --robot ARM [-o DIR]``: an arm's base parameters from a log.

A typer sub-app (``armbench.cli.main`` adds it with ``app.add_typer``); this module imports
typer and rich only, the identification is imported inside the command.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from armbench.cli.batch import _say, _Ui
from armbench.cli.options import DebugOpt, PluginOpt, QuietOpt

__all__ = ["app"]

app = typer.Typer(
    name="identify",
    subcommand_metavar="",
    help="Identify an arm's base parameters from a log (t, q_i, tau_i): docs/identification.md.",
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"], "allow_interspersed_args": True},
)


def _robot(name: str):  # noqa: ANN202 - a Robot, imported lazily
    from armbench.model import robots

    if name.lower().endswith(".urdf"):
        return robots.from_urdf(name)
    return robots.load(name)


@app.callback(invoke_without_command=True)
def identify(
    log: Annotated[
        Path,
        typer.Argument(
            help="A .parquet or .csv log (t, q_0.., tau_0..), or a result folder of "
            "'armbench run' (its timeseries.parquet).",
            metavar="LOG",
            show_default=False,
        ),
    ],
    robot: Annotated[
        str, typer.Option("--robot", "-r", help="The arm: a built-in name or a .urdf file.")
    ],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            help="Write identification.json, base-parameters.csv and uncertainty.toml "
            "(for 'armbench mc --uncertainty') here.",
        ),
    ] = None,
    position: Annotated[
        str,
        typer.Option(
            "--position",
            help="Column prefix of the joint positions: q, or q_meas (a simulated run's "
            "encoder readings).",
        ),
    ] = "q",
    cutoff: Annotated[
        float | None,
        typer.Option(
            "--cutoff", help="Low-pass cut-off for q [Hz] (default: from the q spectrum)."
        ),
    ] = None,
    velocity: Annotated[
        str,
        typer.Option(
            "--velocity", help="filter (derivatives of filtered q) or log (the log's qd_i, qdd_i)."
        ),
    ] = "filter",
    json_: Annotated[bool, typer.Option("--json", help="Machine-readable JSON on stdout.")] = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
    plugin: PluginOpt = None,
) -> None:
    """Fit the base parameters of ROBOT to LOG by weighted least squares; print them with
    their 95 % intervals and the physical-consistency check."""
    ui = _Ui(json_, quiet, debug, plugin)
    with ui.errors():
        from armbench.identify import Log, fit, write_identification
        from armbench.report.store import check_out_dir
        from armbench.util.validate import choice

        choice("--velocity", velocity, ("filter", "log"))
        if out is not None:
            check_out_dir(out)
        arm = _robot(robot)
        res = fit(Log.read(log, position=position), arm, velocity=velocity, cutoff=cutoff)  # type: ignore[arg-type]
        files = write_identification(out, res, arm) if out is not None else {}
        if ui.json:
            ui.emit({**res.to_dict(), "files": {k: str(v) for k, v in files.items()}})
            return
        _print(ui, res)
        for kind, path in files.items():
            _say(ui.out, f"{kind}: {path}")


def _print(ui: _Ui, res) -> None:  # noqa: ANN001 - an Identification
    from rich.table import Table

    from armbench.util.text import markup_safe as escape

    d = res.deriv
    how = (
        f"q filtered at {d.cutoff:.3g} Hz (band edge {d.band:.3g} Hz), {d.trim:.3g} s dropped "
        "at each end"
        if d.method == "filter"
        else "qd, qdd from the log"
    )
    _say(ui.out, f"{res.robot}: {res.base.rank} base parameters from {res.samples} samples; {how}")
    _say(
        ui.out,
        "torque noise (N m) per joint: "
        + ", ".join(f"{s:.3g}" for s in res.sigma)
        + f"; condition number {res.condition:.4g}",
    )
    t = Table(show_edge=False)
    for c in ("parameter", "estimate", "95 % interval", "rel. std %", "description", "combination"):
        t.add_column(c, justify="left" if c in ("parameter", "combination") else "right")
    for r in res.rows():
        t.add_row(
            escape(r["parameter"]),
            f"{r['estimate']:.5g}",
            f"[{r['ci95_low']:.4g}, {r['ci95_high']:.4g}]",
            f"{r['relative_std_percent']:.3g}",
            f"{r['description']:.5g}",
            escape(r["combination"]),
        )
    ui.out.print(t)
    c = res.consistency
    if c.ok:
        _say(
            ui.out,
            f"physically consistent (M positive definite at {c.samples} samples, smallest "
            f"eigenvalue {c.min_eig_M:.4g})",
        )
    else:
        _say(ui.out, "NOT physically consistent:")
        for p in c.problems:
            _say(ui.out, f"  {p}")
