"""Run every benchmark (each ``bench_*.py`` of this folder, in its own process) and report
each one's status; exit status 1 if any failed (a correctness gate tripped, an exception,
a missing dependency).

    .venv/bin/python benchmarks/run_all.py [--json-dir DIR] [--only NAME ...]

With ``--json-dir`` each benchmark writes its figures to ``DIR/<name>.json``. Each
benchmark compares against a baseline measured in its own process, so the ratios it prints
hold on any machine; the absolute times are this machine's.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def benchmarks() -> list[Path]:
    return sorted(HERE.glob("bench_*.py"))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json-dir", type=Path, default=None, help="write DIR/<name>.json")
    ap.add_argument("--only", nargs="+", default=None, help="run only these (e.g. bench_dynamics)")
    args = ap.parse_args(argv)
    todo = benchmarks()
    if args.only:
        known = {p.stem: p for p in todo}
        missing = [o for o in args.only if o.removesuffix(".py") not in known]
        if missing:
            ap.error(f"unknown benchmark(s) {missing}; known: {', '.join(known)}")
        todo = [known[o.removesuffix(".py")] for o in args.only]
    if args.json_dir is not None:
        args.json_dir.mkdir(parents=True, exist_ok=True)
    status: list[tuple[str, int, float]] = []
    for path in todo:
        cmd = [sys.executable, str(path)]
        if args.json_dir is not None:
            cmd += ["--json", str(args.json_dir / f"{path.stem}.json")]
        print(f"\n=== {path.name}: {' '.join(cmd[1:])}", flush=True)
        t0 = time.perf_counter()
        rc = subprocess.run(cmd, cwd=HERE.parent).returncode
        status.append((path.name, rc, time.perf_counter() - t0))
    print("\n=== summary")
    for name, rc, wall in status:
        print(f"  {name:28s} {'ok' if rc == 0 else f'FAILED (exit {rc})':18s} {wall:7.1f} s")
    failed = [name for name, rc, _ in status if rc != 0]
    print(f"{len(status) - len(failed)} of {len(status)} benchmarks ok")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
