"""PNG figures of a set of runs, for papers: desired vs actual trajectories, tracking
errors, commands (torque, and motor voltage and current where the arm has motors).

Drawn with matplotlib's object API on the Agg canvas (no pyplot, no display needed). Long
records are reduced with a min/max decimation that keeps every peak (see
:func:`decimate`), so a figure of a long run looks like the full-rate one.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from armbench.model.chain import ArmSketch
from armbench.sim.result import Result
from armbench.util.procs import bind_to_parent

__all__ = [
    "COLORS",
    "all_events",
    "decimate",
    "same_reference",
    "signal_panels",
    "start_figures",
    "write_figures",
]

COLORS = (
    "#1f77b4",
    "#d62728",
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
    "#bcbd22",
    "#7f7f7f",
)


def decimate(y: np.ndarray, max_points: int) -> np.ndarray:
    """Sample indices that keep the shape of ``y`` (N,) in at most about ``max_points``.

    The record is cut into ``max_points // 2`` buckets and each keeps the index of its
    minimum and its maximum (plus the first and last sample), so peaks, steps and
    saturation edges survive where plain striding would skip them.
    """
    N = int(y.shape[0])
    if N <= max_points:
        return np.arange(N)
    nb = max(1, max_points // 2)
    b = -(-N // nb)
    pad = nb * b - N
    yp = np.concatenate([y, np.full(pad, y[-1])]) if pad else y
    Y = yp.reshape(nb, b)
    base = np.arange(nb) * b
    idx = np.concatenate([base + Y.argmin(axis=1), base + Y.argmax(axis=1), [0, N - 1]])
    return np.unique(np.minimum(idx, N - 1))


def all_events(results: Mapping[str, Result]) -> list[dict[str, Any]]:
    """The events of every run (``result.events``: kind, t, t_end for those that last),
    each (kind, t) once, in time order; copies, so callers may label them."""
    seen: dict[tuple[str, float], dict[str, Any]] = {}
    for res in results.values():
        for ev in res.events:
            seen.setdefault((str(ev["kind"]), float(ev["t"])), dict(ev))
    return sorted(seen.values(), key=lambda e: e["t"])


def signal_panels(results: Mapping[str, Result]) -> list[tuple[str, str, str]]:
    """(attribute, title, unit) of the per-joint signals worth plotting for these runs:
    position, error, torque, and voltage and current unless they are zero in every run
    (an arm without motors, driven in torque)."""
    panels = [
        ("q", "position: reference vs actual", "{unit}"),
        ("e", "tracking error q_ref - q", "{unit}"),
        ("tau", "actuator torque at the joint", "N m"),
    ]
    if any(np.any(r.voltage != 0) for r in results.values()):
        panels.insert(2, ("voltage", "motor voltage", "V"))
    if any(np.any(r.current != 0) for r in results.values()):
        panels.append(("current", "motor current", "A"))
    return panels


def same_reference(results: Sequence[Result]) -> bool:
    first = results[0]
    return all(
        r.q_ref.shape == first.q_ref.shape
        and np.array_equal(r.t, first.t)
        and np.allclose(r.q_ref, first.q_ref, rtol=0, atol=1e-12)
        for r in results[1:]
    )


def start_figures(
    out_dir: str | os.PathLike[str],
    results: Mapping[str, Result],
    *,
    title: str = "",
    dpi: int = 120,
    max_points: int = 2000,
    workers: int = 2,
) -> Callable[[], list[Path]]:
    """Start writing one PNG per signal (``tracking.png``, ``error.png``, ``voltage.png``,
    ``torque.png``, ``current.png``; ``contact.png`` for runs with an environment: the
    normal force, the sensor's reading and the penetration), one panel per joint, every
    run in each, events as dotted vertical lines, in forked workers when ``workers > 1``;
    returns a function that waits for them and returns the paths written, so the caller
    can do other work meanwhile (see :func:`write_figures`)."""
    if not results:
        return list
    d = Path(out_dir)
    d.mkdir(parents=True, exist_ok=True)
    labels = list(results)
    runs = [results[k] for k in labels]
    n = runs[0].n
    joints = runs[0].joints
    events = all_events(results)
    one_ref = same_reference(runs)
    names = {"q": "tracking", "e": "error", "tau": "torque"}
    panels = signal_panels(results)
    jobs = [(d / f"{names.get(attr, attr)}.png", attr, what, unit) for attr, what, unit in panels]
    if any(r.contact for r in runs):
        jobs.append((d / "contact.png", "contact", "contact force and penetration", ""))
    global _JOB
    _JOB = dict(
        labels=labels,
        runs=runs,
        n=n,
        joints=joints,
        events=events,
        one_ref=one_ref,
        title=title,
        dpi=dpi,
        max_points=max_points,
    )
    paths = [job[0] for job in jobs]
    # matplotlib is single-threaded: draw the figures in forked workers when there are
    # several (they inherit the results; only file names cross the pipe)
    if len(jobs) > 1 and workers > 1 and "fork" in mp.get_all_start_methods():
        try:
            # Ctrl-C reaches the whole process group: the workers ignore it and the parent
            # ends them (cancel), so one line is printed, not one traceback per worker
            pool = mp.get_context("fork").Pool(min(workers, len(jobs)), bind_to_parent)
            pending = pool.map_async(_draw, jobs, chunksize=1)
        finally:
            _JOB = None  # the workers have their copy

        def cancel() -> None:
            pool.terminate()
            pool.join()

        def join() -> list[Path]:
            try:
                pending.get()
            except BaseException:
                cancel()
                raise
            pool.close()
            pool.join()
            return paths

        join.cancel = cancel  # type: ignore[attr-defined]
        return join
    try:
        for job in jobs:
            _draw(job)
    finally:
        _JOB = None
    return lambda: paths


def write_figures(
    out_dir: str | os.PathLike[str], results: Mapping[str, Result], **options: Any
) -> list[Path]:
    """Write the PNG figures and return their paths (see :func:`start_figures`)."""
    return start_figures(out_dir, results, **options)()


_JOB: dict[str, Any] | None = None


def _draw(job: tuple[Path, str, str, str]) -> None:
    from matplotlib.figure import Figure

    path, attr, what, unit = job
    J = _JOB
    assert J is not None
    if attr == "contact":
        _draw_contact(path, what, J)
        return
    labels, runs, n, joints, events = J["labels"], J["runs"], J["n"], J["joints"], J["events"]
    one_ref, title, dpi, max_points = J["one_ref"], J["title"], J["dpi"], J["max_points"]
    height = 1.9 * n + 1.0
    fig = Figure(figsize=(8.0, height))
    fig.subplots_adjust(left=0.12, right=0.98, top=1 - 0.75 / height, bottom=0.5 / height + 0.02)
    axes = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    for j, ax in enumerate(axes):
        if attr == "q":
            for k, (label, res) in enumerate(zip(labels, runs, strict=True)):
                if k == 0 or not one_ref:
                    idx = decimate(res.q_ref[:, j], max_points)
                    ax.plot(
                        res.t[idx],
                        res.q_ref[idx, j],
                        color="black" if one_ref else COLORS[k % len(COLORS)],
                        ls="--",
                        lw=1.0,
                        label="reference" if one_ref else f"{label} reference",
                    )
        for k, (label, res) in enumerate(zip(labels, runs, strict=True)):
            y = getattr(res, attr)[:, j]
            idx = decimate(y, max_points)
            ax.plot(res.t[idx], y[idx], color=COLORS[k % len(COLORS)], lw=1.0, label=label)
        for ev in events:
            ax.axvline(ev["t"], color="0.4", ls=":", lw=0.9)
        u = unit.format(unit=joints[j]["unit"])
        ax.set_ylabel(f"{joints[j]['name']} [{u}]")
        ax.grid(True, lw=0.3, alpha=0.6)
    axes[-1].set_xlabel("t [s]")
    axes[0].legend(loc="best", fontsize="small", ncol=min(4, len(labels) + 1))
    import textwrap

    head = f"{title}: {what}" if title else what
    fig.suptitle("\n".join(textwrap.wrap(head, 90)), fontsize="medium")
    fig.savefig(path, dpi=dpi)


def contact_signals(res: Result) -> dict[str, np.ndarray] | None:
    """A contact run's force along the surface normal, the environment's push on the tool
    F . n [N] (what the tool applies on the surface, f = -F, has the opposite sign), the
    sensor's reading along it and the penetration [m]; None without contact."""
    c = res.contact
    if not c:
        return None
    env = res.summary.environment if res.summary is not None else {}
    normal = np.asarray(env.get("normal") or (0.0, 0.0, 1.0), dtype=float)
    normal = normal / max(float(np.linalg.norm(normal)), 1e-300)
    K = res.t.size
    return {
        "F_n": np.asarray(c["F"])[:K] @ normal,
        "F_meas_n": np.asarray(c["F_meas"])[:K] @ normal,
        "depth": np.asarray(c["depth"])[:K],
    }


def _draw_contact(path: Path, what: str, J: dict[str, Any]) -> None:
    from matplotlib.figure import Figure

    labels, runs, events = J["labels"], J["runs"], J["events"]
    title, dpi, max_points = J["title"], J["dpi"], J["max_points"]
    fig = Figure(figsize=(8.0, 5.4))
    fig.subplots_adjust(left=0.12, right=0.98, top=0.88, bottom=0.1, hspace=0.15)
    ax_f, ax_d = fig.subplots(2, 1, sharex=True)
    for k, (label, res) in enumerate(zip(labels, runs, strict=True)):
        sig = contact_signals(res)
        if sig is None:
            continue
        color = COLORS[k % len(COLORS)]
        idx = decimate(sig["F_n"], max_points)
        ax_f.plot(res.t[idx], sig["F_n"][idx], color=color, lw=1.0, label=f"{label}: F . n")
        idx = decimate(sig["F_meas_n"], max_points)
        ax_f.plot(res.t[idx], sig["F_meas_n"][idx], color=color, lw=0.8, ls="--",
                  label=f"{label}: sensor")  # fmt: skip
        idx = decimate(sig["depth"], max_points)
        ax_d.plot(res.t[idx], 1e3 * sig["depth"][idx], color=color, lw=1.0, label=label)
    for ax in (ax_f, ax_d):
        for ev in events:
            ax.axvline(ev["t"], color="0.4", ls=":", lw=0.9)
        ax.grid(True, lw=0.3, alpha=0.6)
    ax_f.set_ylabel("normal force [N]")
    ax_d.set_ylabel("penetration [mm]\n(> 0: in contact)")
    ax_d.set_xlabel("t [s]")
    ax_f.legend(loc="best", fontsize="small", ncol=2)
    import textwrap

    head = f"{title}: {what}" if title else what
    fig.suptitle("\n".join(textwrap.wrap(head, 90)), fontsize="medium")
    fig.savefig(path, dpi=dpi)


# --------------------------------------------------------------------------- the arm in 3-D


def kinematic_arm(res: Result, scenario: Mapping[str, Any] | None = None) -> Any:
    """The arm a run was simulated on, for its kinematics only: the run's own stick figure
    (``res.arm``, an :class:`~armbench.model.chain.ArmSketch` every simulation records and
    ``Result.save`` stores, so any arm - DH-built, perturbed - is drawn); for results
    stored before 0.3, the built-in arm of ``res.summary.robot`` or the URDF the scenario
    document names. None when nothing is at hand (or the joint count differs)."""
    from armbench.model import robots
    from armbench.util.errors import ArmbenchError

    if res.arm is not None:
        return res.arm if res.arm.n == res.n else None

    name = res.summary.robot if res.summary is not None else ""
    robot = None
    try:
        if name in robots.names():
            robot = robots.load(name)
        else:
            tbl = (scenario or {}).get("robot") or {}
            urdf = tbl.get("urdf") if isinstance(tbl, Mapping) else None
            if isinstance(urdf, str) and os.path.isfile(urdf):
                robot = robots.from_urdf(
                    urdf,
                    tool_frame=tbl.get("tool_frame"),
                    fixed_joints=tbl.get("fixed_joints") or (),
                )
    except (ArmbenchError, OSError, ValueError):
        return None
    return robot if robot is not None and robot.n == res.n else None


def arm_motion(res: Result, robot: Any, frames: int = 120, path_points: int = 600) -> dict:
    """The stick figure of ``robot`` (an :class:`~armbench.model.chain.ArmSketch`, or a
    Robot) following run ``res``: the base origin, the origin of every link frame and the
    tool point at ``frames`` instants, and the tool path and the reference path (of q and
    of q_ref) at up to ``path_points`` instants. Positions in metres, base frame.

    Returns ``{"t": [K], "arm": [K][3][n + 2], "tool": [3][P], "ref": [3][P],
    "bounds": [[lo, hi]] * 3}`` as plain lists."""
    N = res.t.size
    kf = np.unique(np.linspace(0, N - 1, min(frames, N)).round().astype(int))
    kp = np.unique(np.linspace(0, N - 1, min(path_points, N)).round().astype(int))
    sketch = robot if isinstance(robot, ArmSketch) else ArmSketch.of(robot)
    arm = [sketch.points(res.q[k]) for k in kf]
    tool = np.array([sketch.tool_point(res.q[k]) for k in kp]).T
    ref = np.array([sketch.tool_point(res.q_ref[k]) for k in kp]).T
    every = np.concatenate([np.concatenate(arm, axis=1), tool, ref], axis=1)
    lo, hi = every.min(axis=1), every.max(axis=1)
    half = 0.55 * float(np.max(hi - lo)) or 0.1  # equal axes: the arm keeps its shape
    mid = 0.5 * (lo + hi)
    return {
        "t": res.t[kf].tolist(),
        "arm": [a.tolist() for a in arm],
        "tool": tool.tolist(),
        "ref": ref.tolist(),
        "bounds": [[float(m - half), float(m + half)] for m in mid],
    }
