"""The sweeps that chose the SCORBOT study's tuned gains (docs/scorbot-study.md).

Each controller family has one or two aggressiveness knobs; every candidate runs the full
24 s study scenario with and without the 2 N m elbow step, under the same plant, sensors
and +-19.1 V supply, and is scored by its Table 6 RMS per joint and Table 7 compensation
time per joint. The score is the sum over joints of RMS / (the paper's best RMS) plus
compensation time / (the paper's best time); the chosen candidate has the lowest score
among those that saturate at most 1 % of the samples and compensate the step on every
joint (a finite time).

    python scripts/tune_scorbot.py [pid|fuzzy|ct|mpc ...]
"""

from __future__ import annotations

import sys
import time

import numpy as np

from armbench import metrics as M
from armbench.controllers.computed_torque import ComputedTorque
from armbench.controllers.fuzzy import FuzzyController
from armbench.controllers.mpc import MPCGravity
from armbench.controllers.pid import PID
from armbench.controllers.voltage_drive import VoltageDrive
from armbench.events import TorqueStep
from armbench.simulation import Scenario, simulate
from armbench.studies import scorbot
from armbench.studies.scorbot_path import joint_reference

PAPER_BEST_RMS = np.array([0.0010, 0.0019, 0.0031])
PAPER_BEST_COMP = np.array([0.45, 0.14, 0.42])


def evaluate(ctrl) -> dict:
    robot = scorbot.plant()
    band = scorbot.compensation_band(robot)

    def sc(events):
        return Scenario(
            robot=robot,
            controller=ctrl,
            reference=joint_reference(),
            duration=scorbot.DURATION,
            events=events,
        )

    a = simulate(sc((TorqueStep(t=scorbot.T_DIST, joint=2, torque=2.0),)))
    b = simulate(sc(()))
    d = a.e - b.e
    comp = [M.compensation_time(a.t, d[:, j], scorbot.T_DIST, abs_band=band[j]) for j in range(3)]
    rms = M.rms(a.q_ref, a.q)
    return {
        "rms": rms,
        "comp": np.array(comp),
        "sat": M.saturated_fraction(a.saturated),
        "score": float(np.sum(rms / PAPER_BEST_RMS) + np.sum(np.array(comp) / PAPER_BEST_COMP)),
    }


def candidates(family: str, model):
    if family == "pid":
        # Eq. (11) literally (derivative from encoder differences) and with the derivative
        # from the tachometer
        for src, scales in (("difference", (1, 2, 4)), ("measured", (1, 4, 8, 16, 32))):
            for s in scales:
                yield (
                    f"{src} Kp x{s}",
                    PID.scorbot_table5(model=model, scale=s, derivative_source=src),
                )
    if family == "fuzzy":
        for gs, ge, ku in ((1, 1, 100), (8, 1, 100), (8, 4, 100), (8, 1, 200)):
            g = ((ge, gs, 1.0), (ge, 5 * gs, 1.0), (ge, gs, 1.0))
            yield (
                f"speed x{gs}, error x{ge}, Ku {ku}",
                FuzzyController(
                    form="incremental",
                    output_gain=ku,
                    gravity_compensation=True,
                    model=model,
                    input_gain=g,
                ),
            )
    if family == "ct":
        for wn in (20, 40, 80, 120):
            Kp, Kv = wn**2, 2 * wn
            yield (
                f"wn {wn}",
                VoltageDrive(
                    ComputedTorque(model=model, Kp=[Kp] * 3, Kd=[Kv] * 3, Ki=[Kp * Kv / 8] * 3),
                    model,
                ),
            )
    if family == "mpc":
        for delta in (1e5, 1e6, 1e7):
            yield f"delta {delta:g}", MPCGravity.scorbot(model, delta=delta, lam=1.0)


def main(families: list[str]) -> None:
    model = scorbot.plant()
    for fam in families:
        print(f"== {fam}")
        for label, ctrl in candidates(fam, model):
            t0 = time.perf_counter()
            try:
                r = evaluate(ctrl)
            except Exception as exc:  # a diverging candidate is a result too
                print(f"{label:32s} failed: {exc}")
                continue
            print(
                f"{label:32s} RMS {np.round(r['rms'], 5)} comp {np.round(r['comp'], 3)} "
                f"sat {np.round(r['sat'], 3)} score {r['score']:.3f} "
                f"({time.perf_counter() - t0:.1f} s)",
                flush=True,
            )


if __name__ == "__main__":
    main(sys.argv[1:] or ["pid", "fuzzy", "ct", "mpc"])
