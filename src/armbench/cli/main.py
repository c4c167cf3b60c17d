"""The ``armbench`` command line: a thin face over the Python API.

Commands: ``robots`` and ``controllers`` (list, or show one), ``run`` (simulate a scenario
file and write results and a report), ``study`` (list, or run a built-in study), ``report``
(rebuild the report of a stored result folder). Every command takes ``--json`` (machine-
readable output on stdout), ``--quiet``, ``--debug`` (full traceback on errors) and
``--plugin MODULE`` (an outside module to import first, repeatable). Errors
are one message on stderr and exit code 1. See ``docs/cli.md``.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import functools
import inspect
import re
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

# Only typer and rich at import time (about 0.1 s): ``--help``, ``robots`` and
# ``controllers`` never import numpy-heavy modules; each command imports what it uses.
import typer
from rich.console import Console
from rich.table import Table

from armbench.cli.options import DebugOpt, PluginOpt, QuietOpt, use_plugins
from armbench.util.text import elide
from armbench.util.text import markup_safe as escape
from armbench.util.version import __version__

if TYPE_CHECKING:
    from armbench.sim.result import Result

app = typer.Typer(
    name="armbench",
    help="Simulate robot arms under closed-loop control and compare controllers.",
    epilog="Start with `armbench robots`, `armbench controllers` and "
    "`armbench run examples/pd-one-link.toml`; see docs/cli.md.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode="markdown",
    context_settings={"help_option_names": ["-h", "--help"]},
)

JsonOpt = Annotated[
    bool, typer.Option("--json", help="Machine-readable JSON on stdout (non-finite numbers: null).")
]
OutOpt = Annotated[
    Path | None,
    typer.Option(
        "--out",
        "-o",
        help="Output folder (default: a new folder armbench-results/TIMESTAMP-NAME).",
    ),
]
CsvOpt = Annotated[
    bool,
    typer.Option(
        "--csv/--no-csv",
        help="Also write each run's data as CSV (several times the Parquet's size; "
        "off by default).",
    ),
]
OverwriteOpt = Annotated[
    bool,
    typer.Option(
        "--overwrite",
        help="Write into --out even when it holds a complete result (else refused before "
        "the study runs).",
    ),
]
NoFiguresOpt = Annotated[
    bool, typer.Option("--no-figures", help="Skip the PNG figures (faster; the HTML report stays).")
]


@dataclasses.dataclass
class _Opts:
    """The output options: given before the command (``armbench --json robots``) or after
    it (``armbench robots --json``), either way."""

    json: bool = False
    quiet: bool = False
    debug: bool = False

    @classmethod
    def merged(cls, json_: bool, quiet: bool, debug: bool) -> _Opts:
        """These flags, or-ed with the ones given before the command."""
        top = _BEFORE_COMMAND
        return cls(json_ or top.json, quiet or top.quiet, debug or top.debug)

    @functools.cached_property
    def out(self) -> Console:
        return Console(quiet=self.quiet or self.json, highlight=False)

    @functools.cached_property
    def err(self) -> Console:
        return Console(stderr=True, highlight=False)


# the options given before the command, set by main() at every invocation
_BEFORE_COMMAND = _Opts()
_BEFORE_PLUGINS: list[str] = []  # its --plugin modules


# --------------------------------------------------------------------------- plumbing


def _emit_json(obj: Any) -> None:
    """Strict JSON on stdout: arrays as lists, non-finite numbers as null."""
    from armbench.util.json import dumps

    typer.echo(dumps(obj, indent=2))


@contextmanager
def _errors(opts: _Opts) -> Iterator[None]:
    """One clear message and exit code 1 for every error, a traceback only with --debug."""
    import tomllib

    from armbench.util.errors import ArmbenchError
    from armbench.util.procs import interrupt_line, terminate_as_interrupt

    try:
        with terminate_as_interrupt():  # SIGTERM (SIGHUP) as Ctrl-C: exit 128 + signal
            yield
    except typer.Exit:
        raise
    except KeyboardInterrupt as e:
        # one line (what was left behind, where the interrupted code says so), exit 130
        # (143 for SIGTERM)
        line, code = interrupt_line(e)
        opts.err.print(escape(line), soft_wrap=True, highlight=False, style="bold red")
        raise typer.Exit(code) from None
    except Exception as e:
        if opts.debug:
            raise
        known = (ArmbenchError, FileNotFoundError, tomllib.TOMLDecodeError, OSError)
        msg = str(e) if isinstance(e, known) else f"unexpected {type(e).__name__}: {e}"
        if not isinstance(e, known):
            msg += " (rerun with --debug for the traceback)"
        msg = elide(msg, 800)  # one line, however large a value it quotes
        if opts.json:
            _emit_json({"error": msg, "type": type(e).__name__})
        else:
            opts.err.print(f"[bold red]error:[/] {escape(msg)}", soft_wrap=True)
        raise typer.Exit(1) from None


@contextmanager
def _compile_notices(opts: _Opts) -> Iterator[None]:
    """One line on stderr when numba compiles (the first run after installing), on a
    terminal and in a log alike; nothing with --quiet or when every kernel is cached."""
    from armbench.util.jit import compile_notices

    def emit(line: str) -> None:
        if not opts.quiet:
            opts.err.print(f"[cyan]note:[/] {escape(line)}", soft_wrap=True)

    with compile_notices(emit):
        yield


class _LazyBar:
    """A rich progress bar that appears only once a run has taken more than a second."""

    def __init__(self, opts: _Opts, description: str):
        self.description = description
        self.console = opts.err
        # a bar only where someone watches: not in logs, pipes or machine-readable mode
        self.enabled = not (opts.quiet or opts.json) and self.console.is_terminal
        self.t0 = time.monotonic()
        self.bar: Any = None
        self.task: Any = None

    def __call__(self, *args: Any) -> None:
        if not self.enabled:
            return
        frac = next((float(a) for a in reversed(args) if isinstance(a, int | float)), None)
        text = next((a for a in args if isinstance(a, str)), None)
        if self.bar is None:
            if time.monotonic() - self.t0 < 1.0:
                return
            from rich.progress import (
                BarColumn,
                Progress,
                TaskProgressColumn,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                TaskProgressColumn(),
                TimeElapsedColumn(),
                TimeRemainingColumn(),
                console=self.console,
                transient=True,
            )
            self.bar.start()
            self.task = self.bar.add_task(escape(self.description), total=1.0)
        upd: dict[str, Any] = {}
        if frac is not None:
            upd["completed"] = min(max(frac, 0.0), 1.0)
        if text:
            upd["description"] = escape(f"{self.description}: {text}")
        self.bar.update(self.task, **upd)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.update(self.task, completed=1.0)
            self.bar.stop()
            self.bar = None


def _out_dir(out: Path | None, name: str, *, keep_complete: bool = False) -> Path:
    """The output folder, checked before any work (a study runs for minutes): what the
    writers refuse at the end is refused here, naming --out; with ``keep_complete`` (a
    study without --overwrite) a complete result there is refused too."""
    if out is not None:
        return _check_out(out, keep_complete)
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    slug = re.sub(r"[^A-Za-z0-9._-]+", "-", name).strip("-.")[:50] or "run"
    base = Path("armbench-results") / f"{stamp}-{slug}"
    d, k = base, 2
    while d.exists():
        d = base.with_name(f"{base.name}-{k}")
        k += 1
    return d


def _check_out(out: Path, keep_complete: bool) -> Path:
    """``--out`` refused now for what would refuse it after the work: a file (or a folder
    under one), a batch folder, a symbolic link where the report is written
    (:func:`armbench.util.lock.refuse_links`), and with ``keep_complete`` a complete
    result. A folder that cannot be written is refused when its lock is taken
    (:func:`_locked`), before any work too."""
    from armbench.report.batch import is_batch_folder
    from armbench.report.store import MANIFEST, REPORT, check_out_dir, folder_status
    from armbench.util.errors import ValidationError
    from armbench.util.lock import refuse_links

    d = check_out_dir(out)
    if not d.is_dir():
        return d
    if is_batch_folder(d):
        raise ValidationError(
            "--out", f"{d} is a batch folder (mc, sweep, tune): choose another folder"
        )
    status = folder_status(d) if keep_complete else None
    if status is not None and status["complete"]:
        raise ValidationError(
            "--out",
            f"{d} holds a complete result (written {status.get('updated', '?')}): add "
            "--overwrite to replace it, or choose another folder",
        )
    for part in ("figures", MANIFEST, REPORT):
        refuse_links(d / part, "--out")
    return d


def _first_line(doc: str | None) -> str:
    """One plain line: the first sentence of a docstring, without markup."""
    from armbench.util.text import summary

    return summary(doc)


def _fmt(v: Any) -> str:
    from armbench.report.tables import format_cell

    return format_cell(v)


# box-drawn table: one space of padding each side and a rule between columns
def _table_width(widths: Sequence[int]) -> int:
    return sum(widths) + 3 * len(widths) + 1


def _show_table(
    console: Console,
    title: str,
    columns: Sequence[str],
    rows: Sequence[Sequence[str]],
    *,
    text: Sequence[int] = (),
    bold: set[tuple[int, int]] | frozenset[tuple[int, int]] = frozenset(),
) -> None:
    """Print a table whose cells (plain text) are never cut.

    Columns listed in ``text`` (descriptions) may wrap; every other cell (numbers, names,
    ranges) keeps its full width. When the table is wider than the terminal it is split
    into tables of fewer columns, each repeating the first one; when even that cannot fit,
    it is printed in a vertical form, one block per row (``column: value`` lines).
    ``bold``: (row, column) cells to mark (the best values)."""
    from rich.cells import cell_len

    text_cols = set(text)
    widths = []
    for c, col in enumerate(columns):
        cells = [cell_len(str(r[c])) for r in rows]
        w = max([cell_len(col), *cells])
        # a text column wraps down to a readable width; a long header may wrap too
        widths.append(min(w, 16) if c in text_cols else max([min(cell_len(col), 12), *cells]))

    def cell(r: int, c: int) -> str:
        v = escape(str(rows[r][c]))
        return f"[bold green]{v}[/]" if (r, c) in bold else v

    groups: list[list[int]] = [[0]]
    for c in range(1, len(columns)):
        if _table_width([widths[k] for k in [*groups[-1], c]]) > console.width:
            groups.append([0])
        groups[-1].append(c)
    if all(_table_width([widths[k] for k in g]) <= console.width for g in groups):
        for g in groups:
            table = Table(title=escape(title), title_justify="left", title_style="bold")
            for c in g:
                table.add_column(
                    escape(columns[c]),
                    justify="right" if c and _numeric(rows, c) else "left",
                    overflow="fold",
                    min_width=widths[c],
                )
            for r in range(len(rows)):
                table.add_row(*(cell(r, c) for c in g))
            console.print(table)
            title = f"{title} (continued)" if not title.endswith("(continued)") else title
        return
    console.print(f"[bold]{escape(title)}[/]")
    key_w = max(cell_len(c) for c in columns[1:]) if len(columns) > 1 else 0
    for r in range(len(rows)):
        console.print(f"  [bold]{cell(r, 0)}[/]")
        for c in range(1, len(columns)):
            if not str(rows[r][c]):
                continue
            pad = " " * (key_w - cell_len(columns[c]))
            console.print(f"    {escape(columns[c])}{pad}  {cell(r, c)}", soft_wrap=True)


def _numeric(rows: Sequence[Sequence[str]], c: int) -> bool:
    """Whether column ``c`` holds numbers (right-aligned)."""
    cells = [str(r[c]) for r in rows if str(r[c])]
    return bool(cells) and all(x[0] in "0123456789-+.[∞−—" for x in cells)


def _print_table(console: Console, tb: Mapping[str, Any]) -> None:
    """A report table (:mod:`armbench.report.tables` format) on the terminal."""
    from armbench.report.tables import best_cells, check_table

    t = check_table(tb, 0)
    rows = [[_fmt(v) for v in row] for row in t["rows"]]
    _show_table(console, t["title"], t["columns"], rows, bold=best_cells(t))


def _print_doc(console: Console, title: str, text: str) -> None:
    """A docstring as plain text (its own line breaks; the terminal wraps long lines)."""
    from armbench.util.text import plain

    console.rule(f"[bold]{escape(title)}[/]", align="left")
    console.print(escape(plain(inspect.cleandoc(text))), soft_wrap=True)


def _with_plugins(sset: Any, modules: Sequence[str] | None) -> Any:
    """The scenario set with the ``--plugin`` modules (given before the command, then
    after it) added to its resolved document's ``plugins``, so that the stored
    scenario.resolved.toml runs again as it is."""
    have = list(sset.doc.get("plugins", []))
    extra = [m for m in dict.fromkeys([*_BEFORE_PLUGINS, *(modules or [])]) if m not in have]
    if not extra:
        return sset
    rest = {k: v for k, v in sset.doc.items() if k != "plugins"}
    return dataclasses.replace(sset, doc={"plugins": have + extra, **rest})


def _version(value: bool) -> None:
    if value:
        typer.echo(f"armbench {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    version: Annotated[
        bool,
        typer.Option("--version", callback=_version, is_eager=True, help="Show the version."),
    ] = False,
    json_: JsonOpt = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
    plugin: PluginOpt = None,
) -> None:
    """Simulate robot arms under closed-loop control and compare controllers.

    Start with `armbench robots`, `armbench controllers`, and `armbench run
    examples/pd-one-link.toml`. `--json`, `--quiet`, `--debug` and `--plugin` work before
    or after the command.
    """
    global _BEFORE_COMMAND, _BEFORE_PLUGINS
    _BEFORE_COMMAND = _Opts(json_, quiet, debug)
    _BEFORE_PLUGINS = list(plugin or [])
    with _errors(_BEFORE_COMMAND):
        use_plugins(plugin)


# --------------------------------------------------------------------------- robots


@app.command()
def robots(
    name: Annotated[str | None, typer.Argument(help="A built-in arm to show in detail.")] = None,
    json_: JsonOpt = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
    plugin: PluginOpt = None,
) -> None:
    """List the built-in arms, or show one: joints, links, motors, limits and sources."""
    from armbench.model import robots as R

    opts = _Opts.merged(json_, quiet, debug)
    with _errors(opts):
        use_plugins(plugin)
        if name is None:
            rows = R.catalog()  # builds no arm: fast
            if opts.json:
                _emit_json(rows)
                return
            _show_table(
                opts.out,
                "Built-in arms",
                ["name", "DOF", "joints", "motors", "description"],
                [
                    [r["name"], str(r["n"]), r["joints"], "yes" if r["motors"] else "no"]
                    + [r["summary"]]
                    for r in rows
                ],
                text=[4],
            )
            opts.out.print("Show one with [bold]armbench robots NAME[/].")
            return
        rb = R.load(name)
        d = R.describe(rb)
        if opts.json:
            _emit_json(d)
            return
        con = opts.out
        g = ", ".join(_fmt(x) for x in d["gravity"])
        con.print(f"[bold]{escape(d['name'])}[/]: {d['n']} joints, gravity [{g}] m/s^2")
        rows = []
        for j, lk in enumerate(d["links"]):
            unit = "m" if lk["joint"] == "prismatic" else "rad"
            rows.append(
                [
                    str(j),
                    lk["name"],
                    lk["joint"],
                    _fmt(lk["mass_kg"]),
                    f"[{_fmt(lk['q_range'][0])}, {_fmt(lk['q_range'][1])}] {unit}",
                    _fmt(lk["qd_max"]),
                    _fmt(lk["tau_max"]),
                    _fmt(lk["Fv"]),
                    f"{_fmt(lk['Fc'][0])} / {_fmt(lk['Fc'][1])}",
                ]
            )
        cols = ["#", "name", "joint", "mass [kg]", "q range", "qd_max", "tau_max", "Fv"]
        _show_table(con, "Links and joints", [*cols, "Fc (+/-)"], rows)
        acts = [(j, lk["actuator"]) for j, lk in enumerate(d["links"]) if "actuator" in lk]
        if acts:
            keys = ("Kt", "Ke", "R", "L", "Jm", "V_max", "I_max", "gear_ratio", "belt_ratio")
            _show_table(
                con,
                "Motors and transmissions",
                ["#", "motor", *keys[:-2], "gear", "belt", "encoder"],
                [
                    [str(j), a["motor"] or "-", *(_fmt(a[k]) for k in keys)]
                    + [str(a["encoder_counts"])]
                    for j, a in acts
                ],
            )
        else:
            con.print("No motor models: the arm is driven in joint torque.")
        if d.get("source"):
            _print_doc(con, "Sources and notes", d["source"])


# --------------------------------------------------------------------------- controllers


@app.command()
def controllers(
    name: Annotated[str | None, typer.Argument(help="A controller to show in detail.")] = None,
    markdown: Annotated[
        bool, typer.Option("--markdown", help="Every built-in law's parameter table, Markdown.")
    ] = False,
    json_: JsonOpt = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
    plugin: PluginOpt = None,
) -> None:
    """List the registered controllers, or show one's parameters, defaults and sources."""
    from armbench import control as C

    opts = _Opts.merged(json_, quiet, debug)
    with _errors(opts):
        use_plugins(plugin)
        if markdown:
            print(C.parameters_markdown(), end="")
            return
        if name is None:
            rows = C.catalog()  # imports no controller: fast
            if opts.json:
                _emit_json(rows)
                return
            _show_table(
                opts.out,
                "Controllers",
                ["name", "output", "description"],
                [[r["name"], r["output"], r["summary"]] for r in rows],
                text=[2],
            )
            opts.out.print("Show one with [bold]armbench controllers NAME[/].")
            return
        info = C.describe(name)
        if opts.json:
            _emit_json(info)
            return
        con = opts.out
        con.print(
            f"[bold]{escape(info['name'])}[/] ({info['module']}.{info['class']}), "
            f"output: {info['output']}"
        )
        con.print(escape(info["summary"]), soft_wrap=True)
        rows = []
        for p in info["parameters"]:
            unit = p["unit"].replace("u", "N m or V") if p["unit"] == "u" else p["unit"]
            rows.append([p["name"], p["type"], unit, p["default_text"], p["description"]])
        _show_table(
            con,
            "Parameters ('u' in a unit: the command, N m or V)",
            ["parameter", "type", "unit", "default", "description"],
            rows,
            text=[1, 4],
        )
        if info["doc"]:
            _print_doc(con, "Details", info["doc"])
        if info["module_doc"]:
            _print_doc(con, "Sources and notes", info["module_doc"])


# --------------------------------------------------------------------------- run


@app.command()
def run(
    scenario: Annotated[Path, typer.Argument(help="A scenario file (.toml, or resolved .json).")],
    out: OutOpt = None,
    duration: Annotated[
        float | None,
        typer.Option(
            "--duration",
            help="Override the run time (seconds); events after the new end are dropped, "
            "with a warning.",
        ),
    ] = None,
    no_figures: NoFiguresOpt = False,
    csv: CsvOpt = False,
    json_: JsonOpt = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
    plugin: PluginOpt = None,
) -> None:
    """Simulate a scenario file, one run per controller; write results and report to --out.

    Writes each run's data (Parquet, CSV), scenario.resolved.toml (every default filled
    in), figures/*.png and report.html.
    """
    from armbench.io.scenarios import load_file

    opts = _Opts.merged(json_, quiet, debug)
    with _errors(opts):
        use_plugins(plugin)
        sset = _with_plugins(load_file(scenario, duration=duration), plugin)
        for w in sset.warnings:
            if not opts.quiet:
                opts.err.print(f"[yellow]warning:[/] {escape(w)}")
        name = sset.name or scenario.stem
        target = _out_dir(out, name)  # a rerun into its folder replaces it, as before
        with _locked(opts, target):
            _run(opts, sset, name, target, no_figures, csv)


@contextmanager
def _locked(opts: _Opts, target: Path) -> Iterator[None]:
    """Hold the output folder's lock: a second writer into it is refused, a stale lock
    (its process ended) taken over with a note (:func:`armbench.util.lock.folder_lock`)."""
    from armbench.util.errors import ValidationError
    from armbench.util.lock import folder_lock

    def note(text: str) -> None:
        if not opts.quiet:
            opts.err.print(f"[cyan]note:[/] {escape(text)}", soft_wrap=True)

    with ExitStack() as held:
        try:
            held.enter_context(folder_lock(target, "--out", note=note))
        except OSError as e:  # read-only, no permission: before any work, naming --out
            raise ValidationError(
                "--out", f"cannot write into {target}: {e.strerror or e}"
            ) from None
        yield


def _run(opts: _Opts, sset: Any, name: str, target: Path, no_figures: bool, csv: bool) -> None:
    """The body of ``run`` once the output folder is held."""
    from armbench.io.scenarios import simulate_all, write_resolved
    from armbench.report import build_report, metrics_tables

    con = opts.out
    con.print(
        f"[bold]{escape(name)}[/]: {len(sset)} controller(s) on "
        f"{escape(sset.scenarios[0].robot.name)}, {sset.scenarios[0].duration:g} s"
    )

    def bar(label: str) -> _LazyBar:
        return _LazyBar(opts, label)

    import warnings

    t0 = time.perf_counter()
    with _compile_notices(opts), warnings.catch_warnings(record=True) as caught:
        # what the runs warn of (an inaccurate contact, a lift-off) as one line each, as
        # the loader's warnings are, not Python's two-line form with the source line
        warnings.simplefilter("always")
        results = simulate_all(sset, progress=bar)
    elapsed = time.perf_counter() - t0
    said = list(dict.fromkeys(str(w.message) for w in caught))
    for w in said:
        if not opts.quiet:
            opts.err.print(f"[yellow]warning:[/] {escape(w)}", soft_wrap=True)
    target.mkdir(parents=True, exist_ok=True)
    resolved = write_resolved(target / "scenario.resolved.toml", sset.doc)
    report = build_report(
        target,
        results,
        title=name,
        scenario=sset,
        figures=not no_figures,
        csv=csv,
    )
    tables = metrics_tables(results)
    if opts.json:
        _emit_json(
            {
                "name": name,
                "out": str(target),
                "report": str(report),
                "resolved": str(resolved),
                "warnings": [*sset.warnings, *said],
                "runs": {lb: _run_json(res) for lb, res in results.items()},
                "tables": tables,
                "elapsed_s": elapsed,
            }
        )
        return
    _print_table(con, tables[0])
    con.print(f"simulated in {elapsed:.2f} s; results in [bold]{escape(str(target))}[/]")
    con.print(f"report: {escape(str(report))}")


def _run_json(res: Result) -> dict[str, Any]:
    return {
        "samples": int(res.t.size),
        "metrics": {k: v for k, v in res.metrics().items()},
        "controller_stats": res.controller_stats,
    }


# --------------------------------------------------------------------------- study


def _studies() -> Any:
    """The studies registry module (``names()`` and ``run(name, **options)``)."""
    from armbench.util.errors import ArmbenchError

    try:
        import armbench.studies as st
    except ImportError as e:
        raise ArmbenchError(f"no studies are available: {e}") from e
    if not (callable(getattr(st, "names", None)) and callable(getattr(st, "run", None))):
        raise ArmbenchError("no studies are available (armbench.studies has no names()/run())")
    return st


def _accepts(fn: Callable[..., Any], name: str) -> bool:
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return name in params or any(p.kind is p.VAR_KEYWORD for p in params.values())


@app.command()
def study(
    name: Annotated[str | None, typer.Argument(help="A built-in study to run.")] = None,
    out: OutOpt = None,
    short: Annotated[
        bool, typer.Option("--short", help="A short variant, where the study has one.")
    ] = False,
    retune: Annotated[
        bool, typer.Option("--retune", help="Redo the study's tuning first, where it has one.")
    ] = False,
    plants: Annotated[
        int | None,
        typer.Option("--plants", help="Held-out plants to evaluate on, where drawn."),
    ] = None,
    option: Annotated[
        list[str] | None,
        typer.Option(
            "--option",
            "-O",
            help="A study option KEY=VALUE, VALUE in TOML syntax and of the type the study "
            'declares (duration=2.0, controllers=["PID"], plant=ideal); repeatable.',
        ),
    ] = None,
    overwrite: OverwriteOpt = False,
    no_figures: NoFiguresOpt = False,
    csv: CsvOpt = False,
    json_: JsonOpt = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
    plugin: PluginOpt = None,
) -> None:
    """List the built-in studies, or run one and write its results and report."""
    from armbench.report import write_study
    from armbench.util.errors import ValidationError

    opts = _Opts.merged(json_, quiet, debug)
    with _errors(opts):
        use_plugins(plugin)
        st = _studies()
        known = list(st.names())
        if name is None:
            rows = [{"name": n, "summary": _study_summary(st, n)} for n in known]
            if opts.json:
                _emit_json(rows)
                return
            _show_table(
                opts.out,
                "Studies",
                ["name", "description"],
                [[r["name"], r["summary"]] for r in rows],
                text=[1],
            )
            opts.out.print("Run one with [bold]armbench study NAME[/] (--short for a quick one).")
            return
        if name not in known:
            raise ValidationError("study", f"unknown study {name!r}; built-in: {', '.join(known)}")
        from armbench.studies.base import option_types, parse_options

        own_run = _study_run(st, name)
        kwargs: dict[str, Any] = parse_options(option or [], own_run, name)
        given = {k: f"--option {k}" for k in kwargs}
        flags = {"short": short or None, "retune": retune or None, "plants": plants}
        declared, more = option_types(own_run) if own_run is not None else ({}, True)
        for key, value in flags.items():
            if value is None:
                continue
            if key not in declared and not more:
                what = "no short variant" if key == "short" else f"no option {key!r}"
                raise ValidationError(f"--{key}", f"study {name!r} has {what}")
            kwargs[key], given[key] = value, f"--{key}"
        n_plants = kwargs.get("plants")
        if isinstance(n_plants, int) and not isinstance(n_plants, bool):
            from armbench.util.limits import RUNS

            # at least one run per plant: sized before anything is simulated or written
            RUNS.check(given.get("plants", "--plants"), n_plants, "")
        target = _out_dir(out, f"{name}-short" if short else name, keep_complete=not overwrite)
        with _locked(opts, target):  # held from before the study runs
            bar = _LazyBar(opts, name)
            if _accepts(st.run, "progress"):
                kwargs["progress"] = bar
            status = None
            if not (opts.quiet or opts.json) and opts.err.is_terminal:
                status = opts.err.status(f"running study {escape(name)}…")
                status.start()
            try:
                with _compile_notices(opts):
                    result = _call_study(st, name, kwargs, given)
            finally:
                bar.close()
                if status is not None:
                    status.stop()
            report = write_study(target, result, figures=not no_figures, csv=csv)
        own = getattr(result, "tables", None)
        tables = [] if own is None or callable(own) else list(own)
        title = str(getattr(result, "title", None) or name)
        if opts.json:
            _emit_json(
                {
                    "name": name,
                    "title": title,
                    "out": str(target),
                    "report": str(report),
                    "runs": list(result.results),
                    "tables": tables,
                }
            )
            return
        con = opts.out
        con.print(f"[bold]{escape(title)}[/]")
        for tb in tables:
            _print_table(con, tb)
        con.print(f"results in [bold]{escape(str(target))}[/]")
        con.print(f"report: {escape(str(report))}")


def _study_run(st: Any, name: str) -> Callable[..., Any] | None:
    """The ``run`` of study ``name``, whose signature declares its options; None for a
    registry that does not expose its studies (their options then pass as given)."""
    registry = getattr(st, "REGISTRY", None)
    get = getattr(registry, "get", None)
    run = getattr(get(name), "run", None) if callable(get) else None
    return run if callable(run) else None


def _call_study(
    st: Any, name: str, kwargs: dict[str, Any], given: Mapping[str, str] | None = None
) -> Any:
    """``st.run(name, **kwargs)``; an option the study does not take is a clear error
    (``progress`` is dropped silently: it is offered, not required). ``given``: option ->
    how the command line gave it (``--option gains``, ``--plants``), the name an error of
    the study about that option's value is given."""
    from armbench.util.errors import ValidationError
    from armbench.util.schema import reprefix

    given = given or {}
    try:
        return st.run(name, **kwargs)
    except ValidationError as e:
        if re.split(r"[.\[]", e.field, maxsplit=1)[0] not in given:
            raise
        reprefix(e, "", given.get)
    except TypeError as e:
        m = re.search(r"unexpected keyword argument '(\w+)'", str(e))
        if not m or m.group(1) not in kwargs:
            raise
        bad = m.group(1)
        if bad == "progress":
            rest = {k: v for k, v in kwargs.items() if k != "progress"}
            return _call_study(st, name, rest, given)
        if bad == "short":
            raise ValidationError("--short", f"study {name!r} has no short variant") from e
        raise ValidationError("--option", f"study {name!r} has no option {bad!r}") from e


def _study_summary(st: Any, name: str) -> str:
    for attr in ("summary", "describe", "description"):
        fn = getattr(st, attr, None)
        if callable(fn):
            try:
                return _first_line(str(fn(name)))
            except Exception:  # a summary is a nicety: never fail the listing for it
                return ""
    return ""


# --------------------------------------------------------------------------- report


@app.command()
def report(
    result_dir: Annotated[
        Path, typer.Argument(help="A folder written by run or study, or a batch folder.")
    ],
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            help="Write the report here (default: into RESULT_DIR); it links to the data "
            "in RESULT_DIR.",
        ),
    ] = None,
    copy_data: Annotated[
        bool,
        typer.Option("--copy-data", help="Copy the runs' data beside the new report too."),
    ] = False,
    allow_incomplete: Annotated[
        bool,
        typer.Option(
            "--allow-incomplete",
            help="Report a folder that was not completely written (interrupted): the runs "
            "it holds, the report marked incomplete.",
        ),
    ] = False,
    no_figures: NoFiguresOpt = False,
    metric: Annotated[
        str | None,
        typer.Option(
            "--metric",
            help="A batch folder's report: the metric of its tables (default: a tuning's "
            "objective metric, else rms).",
        ),
    ] = None,
    json_: JsonOpt = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
    plugin: PluginOpt = None,
) -> None:
    """Rebuild the report of a stored result folder (each run's subfolder is loaded), or
    of a batch folder (mc, sweep, tune: its report.html from runs.parquet and batch.json)."""
    from armbench.report import rebuild

    opts = _Opts.merged(json_, quiet, debug)
    with _errors(opts):
        use_plugins(plugin)
        from armbench.report.batch import default_metric, is_batch_folder, write_batch_report
        from armbench.report.store import incomplete_reason
        from armbench.util.errors import ValidationError

        if result_dir.is_dir() and is_batch_folder(result_dir):
            if allow_incomplete:
                raise ValidationError(
                    "allow-incomplete",
                    f"{result_dir} is a batch folder: its report needs the finished table "
                    "(run the same batch command again: it resumes)",
                )
            # the page embeds its tables and plots: nothing to copy or link beside it
            path = write_batch_report(
                result_dir, metric=metric or default_metric(result_dir), out=out
            )
            if opts.json:
                _emit_json({"report": str(path), "kind": "batch"})
                return
            opts.out.print(f"report: {escape(str(path))}")
            return
        if metric is not None:
            raise ValidationError("metric", "--metric is for a batch folder's report")

        why = incomplete_reason(result_dir) if result_dir.is_dir() else None
        path = rebuild(
            result_dir,
            out,
            figures=not no_figures,
            copy_data=copy_data,
            allow_incomplete=allow_incomplete,
        )
        if why is not None and not opts.quiet:
            opts.err.print(
                f"[yellow]warning:[/] {escape(f'{result_dir}: incomplete results: {why}')}"
            )
        if opts.json:
            _emit_json({"report": str(path)})
            return
        opts.out.print(f"report: {escape(str(path))}")


# --------------------------------------------------------------------------- batch

from armbench.cli.batch import register as _register_batch  # noqa: E402 (mc, sweep, tune)

_register_batch(app)


def _register_identify(app: typer.Typer) -> None:
    from armbench.cli.identify import app as identify_app

    app.add_typer(identify_app, name="identify")


_register_identify(app)


if __name__ == "__main__":  # pragma: no cover
    app()
