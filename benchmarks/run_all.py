"""Run every benchmark and print its figures (each compares against a baseline measured in
the same process): ``python benchmarks/run_all.py``."""

from __future__ import annotations

import runpy
import sys
from pathlib import Path

HERE = Path(__file__).parent
BENCHMARKS = ["bench_dynamics.py", "bench_simulation.py", "bench_controllers.py", "bench_study.py"]


def main() -> None:
    for name in BENCHMARKS:
        print(f"\n=== {name}", flush=True)
        argv = sys.argv
        try:
            sys.argv = [name]
            runpy.run_path(str(HERE / name), run_name="__main__")
        finally:
            sys.argv = argv


if __name__ == "__main__":
    main()
