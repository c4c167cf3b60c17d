"""Redo the SCORBOT study's fair tuning and write ``src/armbench/studies/scorbot_gains.json``.

The same as ``armbench study scorbot --retune`` without the evaluation afterwards: every
controller gets the same number of Optuna TPE trials on the same training plants with the
same objective (:func:`armbench.studies.scorbot.retune_gains`, docs/scorbot-study.md).

    python scripts/tune_scorbot.py [--trials 40] [--train 3] [--seed 0]
"""

from __future__ import annotations

import argparse

from armbench.studies import scorbot


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=40)
    ap.add_argument("--train", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args()
    doc = scorbot.retune_gains(trials=a.trials, train=a.train, seed=a.seed)
    for label, v in doc["controllers"].items():
        print(f"{label:16} objective {v['objective']:.3f}  {v['params']}")
    print(f"written {scorbot.GAINS_FILE} in {doc['seconds']} s")


if __name__ == "__main__":
    main()
