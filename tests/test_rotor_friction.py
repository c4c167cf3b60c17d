"""The rotor friction ``N^2 Bm qd`` is counted once: a torque command means the motor's
torque at the joint, ``N Kt i``, through either drive; the rotor's inertia and friction act
on it in the plant and are compensated only where a law's own model says so
(``include_rotor``), never again by the inverse actuator model
(:func:`armbench.model.terms.voltage_for_torque`, the electrical inverse only)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

import armbench as ab
from armbench.control.base import Measurement, Reference, SimContext
from armbench.control.computed_torque import ComputedTorque, critically_damped
from armbench.control.independent_joint import IndependentJoint
from armbench.control.voltage_drive import VoltageDrive
from armbench.model import robots, terms
from armbench.motion import trajectory as tr
from armbench.sim.plant import DRIVE_CURRENT, DRIVE_VOLTAGE, PlantModel, PlantOptions
from armbench.sim.plant import drive as joint_drive


def ctx_for(n: int, K: int = 10, Ts: float = 1e-3) -> SimContext:
    z = np.zeros((K, n))
    return SimContext(
        n=n, Ts=Ts, q0=np.zeros(n), qd0=np.zeros(n), t=np.arange(K) * Ts, ref_q=z, ref_qd=z,
        ref_qdd=z,
    )  # fmt: skip


def frictionless_scorbot():
    arm = robots.load("scorbot-er-v-plus")
    links = [replace(lk, Fv=0.0, Fc_pos=0.0, Fc_neg=0.0) for lk in arm.links]
    return arm._rebuild(links=links, name=arm.name + " (frictionless)")


def motor_constants(arm):
    acts = arm.actuators
    N = np.array([a.ratio for a in acts])
    Kt, Ke, R, Bm = (np.array([getattr(a.motor, f) for a in acts]) for f in ("Kt", "Ke", "R", "Bm"))
    return N, Kt, Ke, R, Bm


def test_voltage_for_torque_is_the_current_loops_torque():
    """At a fixed speed, the voltage from ``voltage_for_torque(tau, qd)`` drives, through
    the plant's own :func:`~armbench.sim.plant.drive`, the current whose motor torque at
    the joint is ``N Kt i = tau``: the torque a current-loop command ``tau`` gives. Both
    drives then deliver ``tau - N^2 Bm qd`` to the link (the rotor friction subtracted once,
    by the plant). The formula is written out here."""
    arm = frictionless_scorbot()
    N, Kt, Ke, R, Bm = motor_constants(arm)
    tau = np.array([1.5, -2.0, 0.7])
    qd = np.array([0.8, -0.5, 1.2])
    V = terms.voltage_for_torque(tau, qd, N, Kt, Ke, R)
    np.testing.assert_allclose(V, tau * R / (N * Kt) + Ke * N * qd, rtol=1e-14)
    out = {}
    for drive, u in ((DRIVE_VOLTAGE, V), (DRIVE_CURRENT, tau)):
        pm = PlantModel.build(arm, drive, PlantOptions(), 1e-3)
        tau_out, volt, cur = np.zeros(3), np.zeros(3), np.zeros(3)
        for j in range(3):  # the joints are frictionless: the drive's torque reaches the link
            tau_out[j], volt[j], cur[j] = joint_drive(pm.joints[j], False, qd[j], 0.0, float(u[j]))
        np.testing.assert_allclose(N * Kt * cur, tau, rtol=1e-12)
        np.testing.assert_allclose(volt, V, rtol=1e-12)
        out[drive] = tau_out
    np.testing.assert_allclose(out[DRIVE_VOLTAGE], tau - N * N * Bm * qd, rtol=1e-12)
    np.testing.assert_allclose(out[DRIVE_VOLTAGE], out[DRIVE_CURRENT], rtol=1e-12)


def _track(arm, *, Ke: float | None = None) -> dict[str, ab.Result]:
    """Computed torque with the exact model (``arm`` itself, rotor terms included) on
    ``arm``, ideal sensing, rigid plant: once commanding torque, once through the voltage
    drive. ``Ke``: replace the motors' back-EMF constant (plant and model alike)."""
    if Ke is not None:
        links = [
            replace(lk, actuator=replace(lk.actuator, motor=replace(lk.actuator.motor, Ke=Ke)))
            for lk in arm.links
        ]
        arm = arm._rebuild(links=links)
    ref = tr.Sinusoid(amplitude=[0.3, 0.3, 0.3], omega=[2.0, 2.5, 3.0], offset=[0.0, 0.6, 0.9])
    Kp = np.full(3, 100.0)
    ct = ComputedTorque(arm, Kp=Kp, Kd=critically_damped(Kp), include_rotor=True)
    out = {}
    for kind, c in (("torque", ct), ("voltage", VoltageDrive(inner=ct, model=arm))):
        sc = ab.Scenario(
            robot=arm, controller=c, reference=ref, duration=2.0, sensors=ab.Sensors.ideal()
        )
        out[kind] = ab.simulate(sc)
        assert not out[kind].saturated.any()
    return out


def _rms(res) -> float:
    return float(np.sqrt(np.mean(res.e**2)))


def test_computed_torque_through_the_voltage_drive_tracks_like_the_torque_command():
    """Frictionless SCORBOT: computed torque through the voltage drive tracks within a few
    times the error of the same law commanding torque (6.4x here; 18x when the rotor
    friction was compensated twice, by the law and again by the drive's inverse). What
    remains is the back-EMF's change within a held sample: the drive inverts it at the
    sample's speed (next test)."""
    res = _track(frictionless_scorbot())
    ratio = _rms(res["voltage"]) / _rms(res["torque"])
    print(f"RMS error voltage drive / torque command: {ratio:.2f}")
    assert ratio < 8.0


def test_without_back_emf_the_voltage_drive_is_the_current_loop():
    """With a negligible back-EMF constant (1e-9 V s/rad, plant and model) the voltage
    drive's inverse is exact within the sample, so the two runs agree to rounding: the
    drive adds nothing to the law's torque (with the rotor friction counted twice they
    differed by the law's N^2 Bm qd)."""
    res = _track(frictionless_scorbot(), Ke=1e-9)
    assert np.abs(res["voltage"].e - res["torque"].e).max() < 1e-9


def test_independent_joint_voltage_output_is_its_torque_through_the_inverse():
    """One meaning of a torque: the independent-joint law's voltage output is its torque
    output through the electrical inverse, its model's rotor friction (``include_rotor``)
    in beta for both outputs; without ``include_rotor`` neither output compensates it."""
    arm = robots.load("scorbot-er-v-plus")
    N, Kt, Ke, R, _ = motor_constants(arm)
    y = Measurement(q=np.array([0.1, 0.5, 0.8]), qd=np.array([0.4, -0.3, 0.9]), qdd=np.zeros(3))
    r = Reference(q=np.array([0.12, 0.48, 0.83]), qd=np.zeros(3), qdd=np.zeros(3), k=0)
    for inc in (True, False):
        u = {}
        for kind in ("torque", "voltage"):
            c = IndependentJoint(arm, wn=20.0, include_rotor=inc, output_kind=kind)
            u[kind] = np.array(c.step(c.init_state(ctx_for(3)), 0.0, y, r))
            rot_b = np.array([a.reflected_damping for a in arm.actuators])
            np.testing.assert_allclose(c.beta, np.asarray(arm.Fv) + (rot_b if inc else 0.0))
        want = terms.voltage_for_torque(u["torque"], y.qd, N, Kt, Ke, R)
        np.testing.assert_allclose(u["voltage"], want, rtol=1e-12)
