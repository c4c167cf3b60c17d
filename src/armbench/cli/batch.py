"""The batch commands: ``armbench mc``, ``armbench sweep``, ``armbench tune``.

Kept out of ``armbench.cli.main`` so that ``armbench --help`` imports none of it: this module
imports typer and rich only; the batch engine, optuna and dask are imported inside the
commands. :func:`register` adds the commands to the app.
"""

from __future__ import annotations

import json
import re
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer

from armbench.cli.options import DebugOpt, PluginOpt, QuietOpt, use_plugins

__all__ = ["register"]

Scenario = Annotated[Path, typer.Argument(help="A scenario file (.toml, or resolved .json).")]
Vary = Annotated[
    list[str] | None,
    typer.Option(
        "--vary",
        help="An uncertain number: PATH=DIST, e.g. 'robot.links[1].mass=+-10%', "
        "'sensors.noise_q=uniform(0, 1e-4)', 'events[0].t=normal(13, 0.2, 12, 14)'. Repeatable.",
    ),
]
UncFile = Annotated[
    Path | None,
    typer.Option("--uncertainty", help="A TOML file with an [uncertainty] table (PATH = DIST)."),
]
Seed = Annotated[
    int, typer.Option("--seed", help="Master seed: sample i depends on (seed, i) only.")
]
Out = Annotated[
    Path | None,
    typer.Option(
        "--out",
        "-o",
        help="Batch folder (default: armbench-results/TIMESTAMP-KIND-NAME); "
        "the same command on the same folder resumes.",
    ),
]
Workers = Annotated[
    int | None,
    typer.Option("--workers", "-w", help="Local worker processes (default: one per core)."),
]
Dask = Annotated[
    str | None,
    typer.Option(
        "--dask",
        help="Run on dask.distributed: a scheduler ADDRESS (tcp://host:8786) or 'local' "
        "(a LocalCluster of --workers processes).",
    ),
]
Controllers = Annotated[
    list[str] | None,
    typer.Option("--controller", "-c", help="Only this controller (label); repeatable."),
]
NoReport = Annotated[bool, typer.Option("--no-report", help="Skip report.html.")]
JsonOpt = Annotated[
    bool,
    typer.Option(
        "--json",
        help="Machine-readable JSON on stdout (a 'never' statistic: the string \"inf\"; "
        "NaN: null).",
    ),
]


# the library's names of the sizes it refuses (armbench.util.limits), as these commands
# spell them
_OPTIONS = {
    "samples": "--samples",
    "axes": "--set",
    "trials": "--trials",
    "train": "--train",
    "heldout": "--heldout",
    "workers": "--workers",
}


class _Ui:
    def __init__(self, json_: bool, quiet: bool, debug: bool, plugins: list[str] | None = None):
        from rich.console import Console

        self.json, self.quiet, self.debug = json_, quiet, debug
        self.plugins = list(plugins or [])
        self.out = Console(quiet=quiet or json_, highlight=False)
        self.err = Console(stderr=True, highlight=False)

    def emit(self, obj: Any) -> None:
        from armbench.util.json import dumps

        typer.echo(dumps(obj, indent=2))

    @contextmanager
    def errors(self) -> Iterator[None]:
        from armbench.util.errors import ArmbenchError
        from armbench.util.limits import LimitError
        from armbench.util.procs import interrupt_line, terminate_as_interrupt
        from armbench.util.text import elide
        from armbench.util.text import markup_safe as escape

        try:
            with terminate_as_interrupt():  # SIGTERM: stored runs kept, exit 143
                use_plugins(self.plugins)  # imported here: the batch's Plan carries them on
                yield
        except typer.Exit:
            raise
        except KeyboardInterrupt as e:
            line, code = interrupt_line(e, "stored runs kept; the same command resumes")
            self.err.print(f"[bold red]{escape(line)}[/]", soft_wrap=True, highlight=False)
            raise typer.Exit(code) from None
        except Exception as e:
            if self.debug:
                raise
            known = isinstance(e, ArmbenchError | OSError)
            msg = str(e) if known else f"unexpected {type(e).__name__}: {e} (rerun with --debug)"
            if isinstance(e, LimitError):
                msg = f"{_OPTIONS.get(e.field, e.field)}: {e.detail}"
            msg = elide(msg, 800)  # one line, however large a value it quotes
            if self.json:
                self.emit({"error": msg, "type": type(e).__name__})
            else:
                self.err.print(f"[bold red]error:[/] {escape(msg)}", soft_wrap=True)
            raise typer.Exit(1) from None


def _say(console: Any, text: str) -> None:
    """One line of plain text (names, labels, paths): control characters shown escaped
    (:func:`armbench.util.text.markup_safe`), never sent to the terminal raw."""
    from armbench.util.text import markup_safe

    console.print(markup_safe(text), highlight=False, soft_wrap=True)


class _Bar:
    """A rich bar with runs/s, ETA and failures, on a terminal only."""

    def __init__(self, ui: _Ui, what: str):
        self.enabled = not (ui.quiet or ui.json) and ui.err.is_terminal
        self.ui, self.what = ui, what
        self.bar: Any = None
        self.task: Any = None
        self.failures = 0
        self.t0 = time.perf_counter()
        self.start_done: int | None = None

    def __call__(self, row: dict[str, Any], done: int, total: int) -> None:
        if row.get("status") != "ok":
            self.failures += 1
        if not self.enabled:
            return
        if self.bar is None:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(
                TextColumn("{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("{task.fields[rate]:.1f} runs/s"),
                TextColumn("ETA"),
                TimeRemainingColumn(),
                TextColumn("failures {task.fields[failures]}"),
                console=self.ui.err,
                transient=True,
            )
            self.bar.start()
            self.start_done = done - 1  # the rate counts from the first finished run
            self.t0 = time.perf_counter()
            from armbench.util.text import markup_safe

            self.task = self.bar.add_task(markup_safe(self.what), total=total, rate=0.0, failures=0)
        dt = time.perf_counter() - self.t0
        rate = (done - (self.start_done or 0) - 1) / dt if dt > 0 else 0.0
        self.bar.update(self.task, completed=done, rate=rate, failures=self.failures)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.stop()
            self.bar = None


def _uncertainty(vary: list[str] | None, file: Path | None) -> Any:
    from armbench.batch import Uncertainty

    spec: dict[str, Any] = {}
    if file is not None:
        spec.update(Uncertainty.from_file(str(file)).spec)
    if vary:
        spec.update(Uncertainty.parse(vary).spec)
    return Uncertainty.parse(spec)


def _out(out: Path | None, kind: str, scenario: Path) -> Path:
    if out is not None:
        return out
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("armbench-results") / f"{stamp}-{kind}-{scenario.stem}"


def _num(x: float) -> str:
    """A statistic as text: 'never' for inf (the value orders after every number)."""
    if x == float("inf"):
        return "never"
    if x != x:  # NaN: nothing to order
        return "-"
    return f"{x:.4g}"


def _diff(x: float) -> str:
    """A difference A - B as text: +inf where only A never, -inf where only B never."""
    if x in (float("inf"), float("-inf")):
        return "+inf" if x > 0 else "-inf"
    return f"{x:.3g}"


_KIND_NAMES = {"never": "never", "not_measurable": "not measurable", "not_applicable": "n/a"}


def _print_summary(ui: _Ui, summ: dict[str, Any], pairs: list[dict[str, Any]], metric: str) -> None:
    from rich.table import Table

    from armbench.util.text import markup_safe as escape

    # a column per kind beyond numbers that occurs: its count and share of the runs
    kinds = [
        k
        for k in _KIND_NAMES
        if any(st.get(k, 0) for s in summ.values() for st in s.get(metric, []))
    ]
    tb = Table(title=escape(f"{metric} over the samples"), show_lines=False)
    for c in (
        "controller", "joint", "median", "p5", "p95", "median 95 % CI",
        *(_KIND_NAMES[k] for k in kinds), "ok", "failures",
    ):  # fmt: skip
        tb.add_column(c, justify="left" if c == "controller" else "right")
    for label, s in summ.items():
        for j, st in enumerate(s[metric]):
            ci = st.get("median_ci", (float("nan"), float("nan")))
            runs = st.get("runs", s["runs"]) or 1
            tb.add_row(
                escape(label),
                str(j),
                _num(st["median"]),
                _num(st["p5"]),
                _num(st["p95"]),
                escape(f"[{_num(ci[0])}, {_num(ci[1])}]"),
                *(f"{st[k]}/{st['runs']} ({100 * st[k] / runs:.0f} %)" for k in kinds),
                f"{s['ok']}/{s['runs']}",
                f"{100 * s['failure_rate']:.0f} %",
            )
    ui.out.print(tb)
    if kinds:
        ui.out.print(
            "median and percentiles over the runs with a value, 'never' (inf) ordering "
            "last; not measurable, n/a and failed runs counted beside, left out",
            highlight=False,
        )
    from armbench.report.batch import verdict_note

    for p in pairs:
        if p.get("better") in (None, "n/a"):
            continue
        verdict = "no clear winner" if p["better"] == "tie" else f"{p['better']} better"
        if p.get("basis") == "median":  # 'never' samples: +inf where only A never
            lo, hi = p["median_diff_ci"]
            what = f"{_diff(p['median_diff'])} [{_diff(lo)}, {_diff(hi)}] (median)"
        else:
            lo, hi = p["mean_diff_ci"]
            what = f"{p['mean_diff']:.3g} [{lo:.3g}, {hi:.3g}]"
        note = verdict_note(p)
        ui.out.print(
            escape(
                f"joint {p['joint']}: {p['a']} - {p['b']} = {what} over {p['pairs']} paired "
                f"samples: {verdict}" + (f" ({note})" if note else "")
            ),
            highlight=False,
        )


def _json_inf(x: Any) -> Any:
    """JSON has no inf: a 'never' statistic is written as the string "inf" ("-inf"), so it
    stays apart from null (NaN: nothing to order, or no value)."""
    if isinstance(x, float) and x in (float("inf"), float("-inf")):
        return "inf" if x > 0 else "-inf"
    if isinstance(x, dict):
        return {k: _json_inf(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_json_inf(v) for v in x]
    return x


def _finish(ui: _Ui, res: Any, report: bool, metric: str, extra: dict[str, Any]) -> None:
    rep = None
    if report:
        from armbench.report.batch import write_batch_report

        rep = write_batch_report(res.path, metric=metric)
    if ui.json:
        ui.emit(
            {
                "out": str(res.path),
                "table": str(res.path / "runs.parquet"),
                "report": None if rep is None else str(rep),
                "runs": res.table.num_rows,
                "executed": res.executed,
                "failures": res.failures(),
                "wall_s": res.wall_s,
                "summary": _json_inf(res.summary([metric])),
                "paired": _json_inf(res.compare(metric)),
                **_json_inf(extra),
            }
        )
        return
    _print_summary(ui, res.summary([metric]), res.compare(metric), metric)
    _say(
        ui.out,
        f"{res.table.num_rows} runs ({res.executed} run now, {res.failures()} failed) in "
        f"{res.wall_s:.1f} s; table: {res.path / 'runs.parquet'}",
    )
    if rep is not None:
        _say(ui.out, f"report: {rep}")


def mc(
    scenario: Scenario,
    samples: Annotated[int, typer.Option("--samples", "-n", help="Plant samples.")] = 100,
    vary: Vary = None,
    uncertainty: UncFile = None,
    seed: Seed = 0,
    controller: Controllers = None,
    out: Out = None,
    workers: Workers = None,
    dask: Dask = None,
    timeseries: Annotated[
        bool, typer.Option("--timeseries", help="Keep every run's full time series.")
    ] = False,
    metric: Annotated[str, typer.Option("--metric", help="Metric of the summary.")] = "rms",
    no_report: NoReport = False,
    json_: JsonOpt = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
    plugin: PluginOpt = None,
) -> None:
    """Monte Carlo: every controller on the same N plant samples of the uncertainty.

    Writes a batch folder: runs.parquet (a row per run: sample, seed, sampled values,
    every metric per joint, status), envelopes.parquet, report.html. Killed, the same
    command resumes it.
    """
    ui = _Ui(json_, quiet, debug, plugin)
    with ui.errors():
        from armbench import batch

        unc = _uncertainty(vary, uncertainty)
        dask = _dask_address(dask)
        bar = _Bar(ui, f"mc {scenario.stem}")
        try:
            res = batch.monte_carlo(
                scenario,
                unc,
                samples,
                seed=seed,
                out=_out(out, "mc", scenario),
                controllers=controller,
                workers=workers,
                dask=dask,
                progress=bar,
                timeseries=timeseries,
            )
        finally:
            bar.close()
        _finish(ui, res, not no_report, metric, {"kind": "mc"})


# a scheduler's address as dask.distributed reads it: [PROTOCOL://]HOST:PORT
_DASK_ADDRESS = re.compile(
    r"^(?:(?:tcp|tls|ucx|ws|wss)://)?(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):(\d{1,5})$"
)


def _dask_address(address: str | None) -> str | None:
    """``--dask`` checked before anything connects: ``local``, or a scheduler's address
    with a port (``tcp://host:8786``)."""
    from armbench.util.errors import ValidationError

    if address is None or address == "local":
        return address
    m = _DASK_ADDRESS.match(address.strip())
    if not m or not 0 < int(m.group(1)) < 65536:
        raise ValidationError(
            "--dask",
            f"not a scheduler address: {address!r}; write 'local' or "
            "[tcp://]HOST:PORT, e.g. tcp://127.0.0.1:8786 (a port of 1 to 65535)",
        )
    return address.strip()


def _parse_space(items: list[str]) -> dict[str, str]:
    from armbench.util.errors import ValidationError

    space: dict[str, str] = {}
    for s in items:
        k, eq, v = (x.strip() for x in s.partition("="))
        if not eq or not k or not v:
            raise ValidationError(
                "--space", f"write PATH=RANGE, e.g. 'gains.Kp[0]=loguniform(20, 800)', got {s!r}"
            )
        space[k] = v
    return space


def _parse_set(items: list[str]) -> dict[str, list[Any]]:
    import tomllib

    from armbench.util.errors import ValidationError

    axes: dict[str, list[Any]] = {}
    for s in items:
        if "=" not in s:
            raise ValidationError("set", f"write PATH=[v1, v2, ...], got {s!r}")
        k, v = (x.strip() for x in s.split("=", 1))
        try:
            vals = tomllib.loads(f"v = {v}")["v"]
        except tomllib.TOMLDecodeError as e:
            raise ValidationError(k, f"values must be a TOML array, got {v!r} ({e})") from None
        if not isinstance(vals, list):
            vals = [vals]
        axes[k] = vals
    return axes


def sweep(
    scenario: Scenario,
    set_: Annotated[
        list[str],
        typer.Option(
            "--set",
            help="An axis: PATH=[v1, v2, ...], e.g. 'controllers[0].gains.Kp[0]=[100, 200]'; "
            "several --set make a grid.",
        ),
    ],
    samples: Annotated[
        int, typer.Option("--samples", "-n", help="Plant samples per point (1: nominal).")
    ] = 1,
    vary: Vary = None,
    uncertainty: UncFile = None,
    seed: Seed = 0,
    controller: Controllers = None,
    out: Out = None,
    workers: Workers = None,
    dask: Dask = None,
    metric: Annotated[str, typer.Option("--metric", help="Metric of the summary.")] = "rms",
    no_report: NoReport = False,
    json_: JsonOpt = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
    plugin: PluginOpt = None,
) -> None:
    """A grid over key paths (gains, plant, sensors, events), each point on the same plant
    samples; only the controller an axis belongs to runs."""
    ui = _Ui(json_, quiet, debug, plugin)
    with ui.errors():
        from armbench import batch

        unc = _uncertainty(vary, uncertainty)
        dask = _dask_address(dask)
        axes = _parse_set(set_)
        bar = _Bar(ui, f"sweep {scenario.stem}")
        try:
            res = batch.sweep(
                scenario,
                axes,
                uncertainty=unc,
                samples=samples,
                seed=seed,
                out=_out(out, "sweep", scenario),
                controllers=controller,
                workers=workers,
                dask=dask,
                progress=bar,
            )
        finally:
            bar.close()
        points = _sweep_points(res, axes, metric)
        if not ui.json and not ui.quiet:
            from rich.table import Table

            from armbench.util.text import markup_safe as escape

            tb = Table(title=escape(f"median {metric} per point"))
            for c in [
                "point",
                *axes,
                "controller",
                *(f"joint {j}" for j in range(len(points[0]["median"]))),
            ]:
                tb.add_column(escape(c))
            for p in points:
                tb.add_row(
                    str(p["point"]),
                    *(json.dumps(p["values"][a]) for a in axes),
                    escape(p["controller"]),
                    *(
                        _num(x) + (f" ({nv} never)" if nv else "")
                        for x, nv in zip(p["median"], p["never"], strict=True)
                    ),
                )
            ui.out.print(tb)
        _finish(ui, res, not no_report, metric, {"kind": "sweep", "points": points})


def _sweep_points(res: Any, axes: dict[str, list[Any]], metric: str) -> list[dict[str, Any]]:
    """Per point and controller: the median per joint over the runs with a value ('never'
    ordering last) and the count of each kind beside it."""
    import itertools

    from armbench.analysis.stats import describe

    cols = res.table.to_pydict()
    n = 0
    while f"{metric}_{n}" in cols:
        n += 1
    grid = list(itertools.product(*axes.values()))
    out = []
    for p, combo in enumerate(grid):
        for lb in dict.fromkeys(cols["controller"]):
            rows = [
                i
                for i in range(len(cols["run_id"]))
                if cols["point"][i] == p and cols["controller"][i] == lb
            ]
            ds = [
                describe(
                    [cols[f"{metric}_{j}"][i] for i in rows],
                    [cols["status"][i] for i in rows],
                    intervals=False,
                )
                for j in range(n)
            ]
            entry = {
                "point": p,
                "values": dict(zip(axes, combo, strict=True)),
                "controller": lb,
                "median": [d["median"] for d in ds],
            }
            for k in ("never", "not_measurable", "failed"):
                entry[k] = [d[k] for d in ds]
            out.append(entry)
    return out


def tune(
    scenario: Scenario,
    controller: Controllers = None,
    all_: Annotated[
        bool,
        typer.Option(
            "--all",
            help="Comparison mode: tune every controller (or each --controller) with the same "
            "budget and objective, then compare them on the same held-out plants.",
        ),
    ] = False,
    trials: Annotated[int, typer.Option("--trials", "-t", help="Trials per controller.")] = 50,
    objective: Annotated[
        str,
        typer.Option(
            "--objective", help="METRIC (mean over joints), METRIC:max, METRIC:sum or METRIC[j]."
        ),
    ] = "rms",
    space: Annotated[
        list[str] | None,
        typer.Option(
            "--space",
            help="A searched gain: PATH=RANGE, e.g. 'gains.Kp[0]=loguniform(20, 800)' (relative "
            "to the controller). Default: every K*/ *_gain gain within x/5..5x.",
        ),
    ] = None,
    train: Annotated[int, typer.Option("--train", help="Training plant samples per trial.")] = 8,
    heldout: Annotated[
        int, typer.Option("--heldout", help="Held-out plant samples for the final score.")
    ] = 30,
    vary: Vary = None,
    uncertainty: UncFile = None,
    seed: Seed = 0,
    out: Out = None,
    workers: Workers = None,
    dask: Dask = None,
    no_report: NoReport = False,
    json_: JsonOpt = False,
    quiet: QuietOpt = False,
    debug: DebugOpt = False,
    plugin: PluginOpt = None,
) -> None:
    """Tune gains with Optuna's seeded TPE on training plant samples; score the best on
    held-out samples (with --all: every controller, the same budget, then compared)."""
    ui = _Ui(json_, quiet, debug, plugin)
    with ui.errors():
        from armbench import batch
        from armbench.util.errors import ValidationError

        unc = _uncertainty(vary, uncertainty)
        dask = _dask_address(dask)
        sp = _parse_space(space) if space else None
        target = _out(out, "tune", scenario)
        metric = objective.split(":")[0].split("[")[0]
        t0 = time.perf_counter()
        state = {"n": 0}

        def cb(*args: Any) -> None:
            state["n"] += 1
            rec = args[-1]
            if not ui.quiet and not ui.json:
                who = f"{args[0]}: " if len(args) > 1 else ""
                _say(
                    ui.err,
                    f"{who}trial {rec['trial']}: {objective} = {rec['value']:.4g}"
                    + (f" ({rec['failed']} failed)" if rec["failed"] else ""),
                )

        # what tuning one controller and comparing all of them share
        common: dict[str, Any] = dict(
            trials=trials, objective=objective, uncertainty=unc, train=train, heldout=heldout,
            seed=seed, out=target, workers=workers, dask=dask, progress=cb,
        )  # fmt: skip
        if all_:
            if sp:
                raise ValidationError(
                    "space", "with --all, give spaces from Python (batch.compare)"
                )
            cmp = batch.compare(scenario, controllers=controller, **common)
            rep = None
            if not no_report and cmp.table is not None:
                from armbench.report.batch import write_batch_report

                rep = write_batch_report(cmp.path, metric=metric)
            best = {
                lb: {"best_params": r.best_params, "best_value": r.best_value}
                for lb, r in cmp.tuned.items()
            }
            if ui.json:
                ui.emit(
                    {
                        "kind": "compare",
                        "out": str(cmp.path),
                        "report": None if rep is None else str(rep),
                        "tuned": best,
                        "summary": _json_inf(cmp.summary([metric]))
                        if cmp.table is not None
                        else None,
                        "paired": _json_inf(cmp.paired(metric)) if cmp.table is not None else None,
                        "wall_s": time.perf_counter() - t0,
                    }
                )
                return
            for lb, b in best.items():
                _say(
                    ui.out,
                    f"{lb}: best {objective} = {b['best_value']:.4g} with {b['best_params']}",
                )
            if cmp.table is not None:
                _print_summary(ui, cmp.summary([metric]), cmp.paired(metric), metric)
            _say(ui.out, f"folder: {cmp.path}" + (f"; report: {rep}" if rep else ""))
            return
        if not controller or len(controller) != 1:
            raise ValidationError("controller", "give one --controller LABEL (or --all to compare)")
        res = batch.tune(scenario, controller[0], space=sp, **common)
        rep = None
        if not no_report and res.heldout is not None:
            from armbench.report.batch import write_batch_report

            rep = write_batch_report(res.path, metric=metric)
        if ui.json:
            ui.emit(
                {
                    "kind": "tune",
                    "out": str(res.path),
                    "report": None if rep is None else str(rep),
                    "controller": res.label,
                    "best_params": res.best_params,
                    "best_value": res.best_value,
                    "trials": res.trials,
                    "heldout": None
                    if res.heldout is None
                    else _json_inf(res.heldout.summary([metric])),
                    "wall_s": time.perf_counter() - t0,
                }
            )
            return
        _say(
            ui.out,
            f"{res.label}: best {objective} = {res.best_value:.4g} over {train} training samples",
        )
        for k, v in res.best_params.items():
            _say(ui.out, f"  {k} = {v:.6g}")
        if res.heldout is not None:
            for pt, what in ((0, "tuned"), (1, "file's gains")):
                ps = res.heldout.summary([metric], point=pt)
                for st in ps.values():
                    med = ", ".join(_num(x["median"]) for x in st[metric])
                    _say(
                        ui.out,
                        f"held-out ({heldout} samples), {what}: median {metric} per joint {med}",
                    )
        _say(ui.out, f"folder: {res.path}" + (f"; report: {rep}" if rep else ""))


def register(app: typer.Typer) -> None:
    """Add ``mc``, ``sweep`` and ``tune`` to the ``armbench`` app."""
    app.command("mc")(mc)
    app.command("sweep")(sweep)
    app.command("tune")(tune)
