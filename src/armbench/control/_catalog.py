"""What ``armbench controllers`` shows: one plain line per controller and, per parameter,
its type, unit and meaning. Data only (no controller is imported to read it), so the
listing starts fast; tests/test_first_hour.py checks every entry against the class it
describes (module, class, outputs, parameter names).

A parameter's unit may depend on ``output_kind``: ``u`` in a unit stands for the command,
N m for torque output and V for voltage output.
"""

from __future__ import annotations

from typing import NamedTuple


class Param(NamedTuple):
    type: str
    unit: str
    text: str


class Entry(NamedTuple):
    module: str
    cls: str
    outputs: tuple[str, ...]  # what it can command, the default first
    summary: str
    params: dict[str, Param]


GAIN = "float or list (per joint)"
AXES = "float or list (per axis x, y, z)"
MODEL = Param("Robot", "", "the controller's model of the arm (scenario files: model = true)")
OPT_MODEL = Param("Robot or none", "", "an optional model of the arm")

# parameters every controller shares (declared once in controllers.base.Controller)
COMMON = {
    "Ts": Param("float", "s", "controller period"),
    "output_kind": Param("str: torque | voltage", "", "what the command is: N m or V"),
}

_ROTOR = Param("bool", "", "add the reflected rotor inertia and friction of the motors")
_FRICTION = Param("bool", "", "add the model's friction to the feed-forward")
_ADAPT = {
    "Gamma": Param("float or list (per parameter)", "", "adaptation gain"),
    "parameters": Param("str: links | full", "", "which inertial parameters adapt"),
    "mass_floor": Param("float", "", "lowest allowed link mass, as a fraction of the initial"),
    "friction_compensation": _FRICTION,
    "include_rotor": _ROTOR,
    "record": Param("bool", "", "keep the estimate of every sample (stats()['theta'])"),
}
_LIMITS = {
    "u_min": Param(GAIN + " or none", "u", "lower command limit (none: the model's or none)"),
    "u_max": Param(GAIN + " or none", "u", "upper command limit (none: the model's or none)"),
}
_CART = {
    "cartesian_reference": Param(
        "Trajectory or none", "m", "tool-point path (none: fk of the joint reference)"
    ),
    "gravity_compensation": Param("bool", "", "add the model's gravity torque g(q)"),
}

_TASK = "float or list (per task axis)"
_FORCE = {
    "model": OPT_MODEL,
    "f_d": Param("float, list or steps", "N", "force set-point (steps in time: ForceSetpoint)"),
    "axes": Param("list or none", "", "the task axes of the tool point (none: the first n)"),
}
_PURE_IMPEDANCE = {
    "mass": Param(_TASK, "kg", "target impedance: inertia"),
    "damping": Param(_TASK, "N s/m", "target impedance: damping"),
    "stiffness": Param(_TASK, "N/m", "target impedance: stiffness"),
    "Kp": Param(GAIN, "N m/rad or N/m", "inner joint position loop: proportional gain"),
    "Kd": Param(GAIN, "N m s/rad or N s/m", "inner joint position loop: velocity gain"),
    "ik_iterations": Param("int", "", "Gauss-Newton steps per sample for the inner IK"),
}

CATALOG: dict[str, Entry] = {
    "adaptive-impedance": Entry(
        "force",
        "AdaptiveImpedance",
        ("torque",),
        "Impedance control whose force gains adapt to an unknown environment (textbook).",
        {
            **_FORCE,
            **_PURE_IMPEDANCE,
            "force_axis": Param("int", "", "the task axis whose force is tracked"),
            "xe_hat": Param("float", "m", "believed environment location on that axis"),
            "ke_hat": Param("float", "N/m", "believed environment stiffness"),
            "wp": Param("float", "", "weight of the force error in q"),
            "wv": Param("float", "s", "weight of the force error rate in q"),
            **{
                k: Param("float", "", f"PI adaptation gain ({k})")
                for k in ("a1", "a2", "b1", "b2", "c1", "c2")
            },
            "Kp_f0": Param("float", "m/N", "initial force gain Kp_f(0) of the reference"),
            "Kd_f0": Param("float", "m s/N", "initial force-rate gain Kd_f(0) of the reference"),
        },
    ),
    "force-spring": Entry(
        "force",
        "ForceControl",
        ("torque",),
        "Force control of the tool pushing on a spring-like environment (textbook).",
        {
            **_FORCE,
            "direction": Param("list of 3 floats", "", "push direction (unit, base frame)"),
            "ke": Param("float", "N/m", "environment stiffness the law assumes"),
            "Kp_f": Param("float", "1/s^2", "force loop: gain on the force error"),
            "Kd_f": Param("float", "1/s", "force loop: gain on the force rate (via ke x')"),
            "mass": Param("float or none", "kg", "mass the law assumes (none: the model's)"),
            "law": Param("str: 8.82 | 8.80", "", "force rate from k_e x' or from the force"),
        },
    ),
    "hybrid-force-position": Entry(
        "force",
        "HybridForcePosition",
        ("torque",),
        "Hybrid position/force control: position on some task axes, force on the rest.",
        {
            **_FORCE,
            "C": Param("list (per task axis)", "", "selection: 1 position, 0 force"),
            "Kp": Param(_TASK, "1/s^2", "position loop: proportional gain"),
            "Kd": Param(_TASK, "1/s", "position loop: velocity gain"),
            "Kp_f": Param(_TASK, "1/s^2", "force loop: gain on the force error"),
            "Ki_f": Param(_TASK, "1/s^3", "force loop: gain on the force error's integral"),
            "Kd_f": Param(_TASK, "1/s", "force loop: gain on the force rate (via ke x')"),
            "ke": Param("float", "N/m", "environment stiffness the law assumes"),
        },
    ),
    "impedance": Entry(
        "force",
        "Impedance",
        ("torque",),
        "Impedance control: the tool behaves as a spring and damper on the task axes.",
        {
            **_FORCE,
            "Kp": Param(_TASK, "N/m", "task-space position gain: the stiffness the wall sees"),
            "Kd": Param(_TASK, "N s/m", "task-space velocity gain: the damping the wall sees"),
            "gravity": Param("bool", "", "add the model's gravity torque"),
        },
    ),
    "impedance-position": Entry(
        "force",
        "PureImpedance",
        ("torque",),
        "Impedance control through an inner joint position loop (the pure scheme).",
        {**_FORCE, **_PURE_IMPEDANCE},
    ),
    "adaptive-computed-torque": Entry(
        "adaptive",
        "AdaptiveComputedTorque",
        ("torque",),
        "Computed torque whose inertial parameters adapt online (Craig's scheme).",
        {
            "model": MODEL,
            "Kp": Param(GAIN, "1/s^2", "outer-loop position gain"),
            "Kd": Param(GAIN, "1/s", "outer-loop velocity gain"),
            "Q": Param("float or matrix", "", "Lyapunov weight of the adaptation law"),
            **_ADAPT,
        },
    ),
    "bang-bang": Entry(
        "bangbang",
        "BangBang",
        ("torque", "voltage"),
        "Three-level relay per joint: full command one way, the other way, or off.",
        {
            "u_max": Param(GAIN, "u", "positive command level"),
            "u_min": Param(GAIN + " or none", "u", "negative command level (none: -u_max)"),
            "deadband": Param(GAIN, "rad", "half-width of the off band"),
            "hysteresis": Param(GAIN, "rad", "width of the switching hysteresis"),
            "lam": Param(GAIN, "s", "velocity weight of the switching signal"),
        },
    ),
    "cartesian-pd": Entry(
        "cartesian",
        "CartesianPD",
        ("torque",),
        "PD on the tool-point position through the Jacobian transpose, plus gravity.",
        {
            "model": MODEL,
            "Kp": Param(AXES, "N/m", "Cartesian stiffness"),
            "Kd": Param(AXES, "N s/m", "Cartesian damping"),
            "Kq": Param(GAIN, "N m s/rad", "joint damping for motion the tool does not see"),
            **_CART,
        },
    ),
    "computed-torque": Entry(
        "computed_torque",
        "ComputedTorque",
        ("torque",),
        "Inverse-dynamics control: the model cancels the arm, a PD (or PID) servo remains.",
        {
            "model": MODEL,
            "Kp": Param(GAIN, "1/s^2", "servo position gain"),
            "Kd": Param(GAIN, "1/s", "servo velocity gain"),
            "Ki": Param(GAIN, "1/s^3", "servo integral gain (needs Ki < Kp Kd)"),
            "friction_compensation": _FRICTION,
            "include_rotor": _ROTOR,
        },
    ),
    "fuzzy": Entry(
        "fuzzy.controller",
        "FuzzyController",
        ("voltage",),
        "Mamdani fuzzy controller per joint, from a rule base (the SCORBOT paper's Table 4).",
        {
            "rule_base": Param("str, system or list", "", "a preset name or rule bases"),
            "grid": Param("int", "", "control-surface points per input (odd)"),
            "exact": Param("bool", "", "run exact inference instead of the surface"),
            "form": Param("str: positional | incremental", "", "what the output is"),
            "output_gain": Param("float", "1/s", "rate gain of the incremental form"),
            "input_gain": Param("list or none", "", "factors on (e, e', e'') before the universes"),
            "gravity_compensation": Param(
                "bool", "", "add the gravity and friction voltage of the model"
            ),
            "model": OPT_MODEL,
        },
    ),
    "independent-joint": Entry(
        "independent_joint",
        "IndependentJoint",
        ("torque", "voltage"),
        "Per-joint PD/PID servo tuned by natural frequency and damping (textbook design).",
        {
            "model": MODEL,
            "wn": Param(GAIN, "rad/s", "closed-loop natural frequency"),
            "zeta": Param(GAIN, "", "closed-loop damping ratio"),
            "Ki": Param(GAIN, "1/s^3", "servo integral gain"),
            "J_link": Param(GAIN + " or none", "kg m^2", "link inertia (none: diag M(q))"),
            "q_design": Param(
                "list or none", "rad", "posture of the design inertia (none: the start)"
            ),
            "include_rotor": _ROTOR,
            "w_res0": Param(GAIN + " or none", "rad/s", "lowest structural resonance"),
            "J_res0": Param(GAIN + " or none", "kg m^2", "inertia the resonance was seen at"),
            "gravity_compensation": Param("bool", "", "add the model's gravity torque"),
        },
    ),
    "mpc-g": Entry(
        "mpc",
        "MPCGravity",
        ("voltage",),
        "Per-joint model predictive control of the motor voltage, plus gravity feed-forward.",
        {
            "model": OPT_MODEL,
            "N2": Param("int or list (per joint)", "samples", "prediction horizon"),
            "Nu": Param("int or list (per joint)", "samples", "control horizon"),
            "delta": Param(GAIN, "1/rad^2", "weight of the predicted error"),
            "lam": Param(GAIN, "1/V^2", "weight of the voltage increments"),
            "V_max": Param(GAIN + " or none", "V", "voltage bound (none: the motors')"),
            "dV_max": Param(GAIN + " or none", "V/sample", "bound on the increments"),
            "gravity_scale": Param("float", "", "factor on the feed-forward (0: plain MPC)"),
            "inertia": Param(GAIN + " or none", "kg m^2", "link inertia of the joint model"),
            "viscous": Param(GAIN + " or none", "N m s/rad", "viscous friction of the model"),
            "dist_gain": Param("float", "", "gain of the disturbance estimate, 0 to 1"),
            "layout": Param("str: stacked | per_joint", "", "one QP or one per joint"),
            "eps_abs": Param("float", "", "OSQP absolute tolerance"),
            "eps_rel": Param("float", "", "OSQP relative tolerance"),
            "max_iter": Param("int", "", "OSQP iteration limit"),
            "polishing": Param("bool", "", "OSQP solution polishing"),
            "osqp_options": Param("table or none", "", "further OSQP settings"),
            "inverse_model": Param(
                "InverseActuatorModel or none", "", "identified V(tau, qd, qdd) feed-forward"
            ),
        },
    ),
    "mrac": Entry(
        "mrac",
        "MRAC",
        ("voltage", "torque"),
        "Model-reference adaptive velocity control per joint, its model identified by RLS.",
        {
            "subsystem": Param("int: 1 | 2 | 3", "", "which joint model is identified"),
            "c": Param(GAIN, "", "position gain per sample, in (0, 2)"),
            "d1": Param("float", "", "velocity-error polynomial 1 + d1/z, |d1| < 1"),
            "lam": Param("float", "", "RLS forgetting factor"),
            "F0": Param("float", "", "initial covariance scale"),
            "trace_max": Param("float or none", "", "covariance bound (none: trace F(0))"),
            "b0": Param(GAIN + " or none", "rad/(s u)", "initial input gain"),
            "b0_min": Param(GAIN + " or none", "rad/(s u)", "lowest input gain estimate"),
            "current_limit": Param("bool", "", "also keep the motor current within I_max"),
            **_LIMITS,
            "model": OPT_MODEL,
        },
    ),
    "pd": Entry(
        "pd",
        "PD",
        ("torque", "voltage"),
        "Joint-space PD: u = Kp (q_ref - q) + Kd (qd_ref - qd), per joint.",
        {
            "Kp": Param(GAIN, "u/rad", "position gain"),
            "Kd": Param(GAIN, "u s/rad", "velocity gain"),
        },
    ),
    "pid": Entry(
        "pid",
        "PID",
        ("torque", "voltage"),
        "Per-joint PID with derivative filter, anti-windup and limits (parallel or velocity).",
        {
            "Kp": Param(GAIN, "u/rad", "proportional gain"),
            "Ki": Param(GAIN, "u/(rad s)", "integral gain"),
            "Kd": Param(GAIN, "u s/rad", "derivative gain"),
            "form": Param("str: parallel | velocity", "", "positional or incremental law"),
            "derivative": Param("str: error | measurement", "", "what is differentiated"),
            "derivative_source": Param(
                "str: difference | measured", "", "backward difference or the sensors' velocity"
            ),
            "Tf": Param(GAIN, "s", "derivative filter time constant"),
            "KT": Param(GAIN, "1/s", "back-calculation anti-windup gain (needs limits)"),
            **_LIMITS,
            "model": OPT_MODEL,
        },
    ),
    "pid-gravity": Entry(
        "pid_gravity",
        "PIDGravity",
        ("torque",),
        "PID plus the model's gravity torque, per joint (industrial practice).",
        {
            "model": MODEL,
            "Kp": Param(GAIN, "N m/rad", "proportional gain"),
            "Kd": Param(GAIN, "N m s/rad", "derivative gain"),
            "Ki": Param(GAIN, "N m/(rad s)", "integral gain"),
            "gravity_at": Param("str: measured | reference", "", "where g(q) is evaluated"),
            **_LIMITS,
            "KT": Param(GAIN, "1/s", "back-calculation anti-windup gain (needs limits)"),
        },
    ),
    "resolved-rate": Entry(
        "cartesian",
        "ResolvedRate",
        ("torque",),
        "Resolved-rate control: tool velocity through the damped inverse Jacobian.",
        {
            "model": MODEL,
            "Kx": Param(AXES, "1/s", "Cartesian position gain"),
            "Kd": Param(GAIN, "N m s/rad", "joint velocity servo gain"),
            "damping": Param("float", "m", "damped least-squares lambda (0: pseudo-inverse)"),
            "Kq": Param(GAIN, "N m/rad", "gain on the integrated joint command"),
            **_CART,
        },
    ),
    "rule-based-supervisor": Entry(
        "supervisor",
        "RuleBasedSupervisor",
        ("voltage", "torque"),
        "Switches each joint between a robust and a default controller by five rules.",
        {
            "robust": Param("Controller", "", "the robust controller (control 1)"),
            "default": Param("Controller", "", "the default controller (control 2)"),
            "q0": Param("float", "rad/s or m/s", "velocity threshold of the rules"),
            "s0": Param("float", "", "threshold of Rule 4's ratio"),
            **{f"m{k}": Param("int", "samples", f"Rule {k}'s sample count") for k in range(1, 6)},
            "accel_jump": Param(
                "float", "", "Rule 2's threshold on the reference acceleration change"
            ),
            "s_floor": Param("float", "rad/s", "floor of Rule 4's ratio denominator"),
            "fail_sigma": Param("float", "", "Rule 3's detection margin"),
            "lam": Param("float", "", "the monitor's RLS forgetting factor"),
            "F0": Param("float", "", "the monitor's initial covariance scale"),
        },
    ),
    "slotine-li": Entry(
        "slotine_li",
        "SlotineLi",
        ("torque",),
        "Slotine-Li adaptive control: sliding variable plus online parameter estimates.",
        {
            "model": MODEL,
            "Lambda": Param(GAIN, "1/s", "sliding-surface slope"),
            "K": Param(GAIN, "N m s/rad", "gain on the sliding variable"),
            **_ADAPT,
        },
    ),
    "two-level": Entry(
        "two_level",
        "TwoLevel",
        ("torque", "voltage"),
        "A supervisor that feeds a joint servo set-points in increments (Ts is the servo's).",
        {
            "servo": Param("Controller", "", "the joint controller"),
            "increments": Param("int", "", "servo samples per supervisor sample"),
        },
    ),
    "voltage-drive": Entry(
        "voltage_drive",
        "VoltageDrive",
        ("voltage",),
        "Turns a torque controller's command into motor voltages (inverse motor model).",
        {
            "inner": Param("Controller", "", "the torque controller (its Ts is used)"),
            "model": MODEL,
        },
    ),
}
