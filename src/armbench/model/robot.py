"""Robot description (immutable, validated) and its dynamics and kinematics on Pinocchio.

A :class:`Robot` is a serial chain of revolute and prismatic joints. Each :class:`Link`
holds the joint that moves it and the rigid body it carries, expressed in the *joint frame*
(the frame that moves with the joint; for modified DH that is Craig's frame {i}). Built
from standard or modified DH parameters (:meth:`Robot.from_dh`) or from URDF
(:func:`armbench.model.robots.from_urdf`); :func:`armbench.model.robots.to_urdf` writes one
as URDF (both in :mod:`armbench.model.urdf`, which this module does not import).

Dynamics are the textbook's (Craig Eq. 6.59; SCORBOT paper Eq. 5; thesis Eq. II.27)::

    tau = M(q) qdd + C(q, qd) qd + g(q) + F(qd)

computed by Pinocchio (RNEA, ABA, CRBA, the joint-torque regressor). All quantities are
link side: the rotor inertia reflected through the gears belongs to the actuator model
(:mod:`armbench.model.actuators`), which the simulator adds as Pinocchio "armature".

Coulomb friction is ``Fc * sign(qd)`` with direction-dependent levels (SCORBOT Table 1,
F_eca / F_ecb). The sign is regularized as ``tanh(qd / coulomb_velocity)`` so that a
fixed-step integrator neither chatters nor crawls at zero speed; ``coulomb_velocity``
defaults to 1e-3 rad/s (m/s), below any speed the studies care about.
"""

from __future__ import annotations

import math
import threading
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from typing import Any, Literal

import numpy as np
import pinocchio as pin

from armbench.model.actuators import Actuator
from armbench.model.terms import add_friction
from armbench.util.errors import SingularityWarning, UnreachableError, ValidationError

JointType = Literal["revolute", "prismatic"]
_JOINT_ALIASES = {
    "revolute": "revolute",
    "r": "revolute",
    "prismatic": "prismatic",
    "p": "prismatic",
}


def _num(v: Any) -> str:
    """A number for messages as the user wrote it: ``nan``, ``-1.0`` (not
    ``np.float64(nan)``)."""
    try:
        return repr(float(v))
    except (TypeError, ValueError):
        return repr(v)


def _arr(value: Any, shape: tuple[int, ...], field_: str) -> np.ndarray:
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValidationError(field_, f"must be numbers of shape {shape}, got {value!r}") from None
    if a.shape != shape:
        raise ValidationError(field_, f"must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValidationError(field_, f"must be finite, got {a.tolist()}")
    a.setflags(write=False)
    return a


def rot_x(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def trans(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    T[:3, 3] = (x, y, z)
    return T


def check_inertia(inertia: np.ndarray, field_: str) -> None:
    """Physical consistency of a rotational inertia about the centre of mass.

    Symmetric, positive semi-definite (zero only for point masses and slender rods), and
    its principal moments obey the triangle inequality I1 + I2 >= I3.
    """
    if not np.allclose(inertia, inertia.T, atol=1e-12, rtol=1e-9):
        raise ValidationError(field_, "must be symmetric")
    ev = np.linalg.eigvalsh(inertia)
    tol = 1e-12 + 1e-9 * max(abs(ev).max(), 0.0)
    if ev[0] < -tol:
        raise ValidationError(
            field_, f"must be positive semi-definite, got principal moments {ev.tolist()}"
        )
    if ev[0] + ev[1] < ev[2] - tol:
        raise ValidationError(
            field_,
            f"principal moments {ev.tolist()} break the triangle inequality I1 + I2 >= I3",
        )


@dataclass(frozen=True)
class Link:
    """One joint and the body it moves, in the joint frame.

    placement: 4x4 pose of this joint's frame in the previous joint's frame at q = 0 (for
    the first joint: in the robot base frame). axis: joint axis in the joint frame.
    mass [kg], com [m] (in the joint frame), inertia [kg m^2] about the com, joint-frame
    axes. Limits: q_min < q_max [rad or m], qd_max, tau_max > 0. Friction at the joint:
    Fv viscous [N m s/rad], Fc_pos / Fc_neg Coulomb levels for positive / negative motion.
    frame: pose of the link's own (e.g. standard-DH) frame in the joint frame, for fk.
    """

    name: str
    joint_type: JointType
    placement: np.ndarray
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    axis: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    q_min: float = -math.pi
    q_max: float = math.pi
    qd_max: float = 10.0
    tau_max: float = 100.0
    Fv: float = 0.0
    Fc_pos: float = 0.0
    Fc_neg: float = 0.0
    actuator: Actuator | None = None
    frame: np.ndarray = field(default_factory=lambda: np.eye(4))
    index: int = 0  # position in the chain, for error messages

    def __post_init__(self) -> None:
        p = f"links[{self.index}]"
        jt = _JOINT_ALIASES.get(str(self.joint_type).lower())
        if jt is None:
            raise ValidationError(
                f"{p}.joint_type",
                f"unknown joint type {self.joint_type!r}; allowed: revolute, prismatic",
            )
        object.__setattr__(self, "joint_type", jt)
        object.__setattr__(self, "placement", _arr(self.placement, (4, 4), f"{p}.placement"))
        object.__setattr__(self, "frame", _arr(self.frame, (4, 4), f"{p}.frame"))
        object.__setattr__(self, "com", _arr(self.com, (3,), f"{p}.com"))
        object.__setattr__(self, "inertia", _arr(self.inertia, (3, 3), f"{p}.inertia"))
        axis = _arr(self.axis, (3,), f"{p}.axis")
        nrm = float(np.linalg.norm(axis))
        if nrm < 1e-9:
            raise ValidationError(f"{p}.axis", "must be a non-zero vector")
        axis = axis / nrm
        axis.setflags(write=False)
        object.__setattr__(self, "axis", axis)
        if not (math.isfinite(self.mass) and self.mass > 0):
            raise ValidationError(f"{p}.mass", f"must be positive (kg), got {_num(self.mass)}")
        check_inertia(self.inertia, f"{p}.inertia")
        if not (self.q_min < self.q_max):
            raise ValidationError(
                f"{p}.q_min",
                f"limits out of order: q_min = {self.q_min} must be < q_max = {self.q_max}",
            )
        for f in ("qd_max", "tau_max"):
            v = getattr(self, f)
            if not v > 0:
                raise ValidationError(f"{p}.{f}", f"must be positive, got {_num(v)}")
        for f in ("Fv", "Fc_pos", "Fc_neg"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v >= 0):
                raise ValidationError(f"{p}.{f}", f"must be >= 0, got {_num(v)}")
        if self.actuator is not None and not isinstance(self.actuator, Actuator):
            raise ValidationError(f"{p}.actuator", "must be an armbench.model.actuators.Actuator")


@dataclass(frozen=True)
class DH:
    """One row of a DH table. Standard (Denavit-Hartenberg): the link transform is
    Rz(theta) Tz(d) Tx(a) Rx(alpha); modified (Craig): Rx(alpha) Tx(a) Rz(theta) Tz(d),
    where this row's a and alpha are Craig's a_{i-1}, alpha_{i-1}. For a revolute joint
    theta = sign * q + theta (offset); for a prismatic joint d = sign * q + d (offset).
    Mass properties are given in the DH link frame {i}.
    """

    a: float
    alpha: float
    d: float
    theta: float = 0.0
    joint_type: str = "revolute"
    sign: float = 1.0


class Robot:
    """An immutable serial-chain robot description with its Pinocchio model.

    Use :meth:`from_dh`, :func:`armbench.model.robots.load` or
    :func:`armbench.model.robots.from_urdf`.
    """

    # descriptive extras some arms carry (set by from_dh and the URDF reader; not always
    # present, so read them with getattr)
    dh: tuple[Any, ...]
    dh_convention: str
    source: str

    def __init__(
        self,
        name: str,
        links: Sequence[Link],
        *,
        gravity: Sequence[float] = (0.0, 0.0, -9.81),
        tool: np.ndarray | None = None,
        base: np.ndarray | None = None,
        coulomb_velocity: float = 1e-3,
        doc: str = "",
        analytic_ik: Callable[..., np.ndarray] | None = None,
        payload: tuple[float, np.ndarray, np.ndarray] | None = None,
    ):
        if not links:
            raise ValidationError("links", "a robot needs at least one link")
        self.name = str(name)
        self.links: tuple[Link, ...] = tuple(
            replace(lk, index=i) if lk.index != i else lk for i, lk in enumerate(links)
        )
        self.gravity_acc = _arr(gravity, (3,), "gravity")
        self.tool = _arr(np.eye(4) if tool is None else tool, (4, 4), "tool")
        self.base = _arr(np.eye(4) if base is None else base, (4, 4), "base")
        if not coulomb_velocity > 0:
            raise ValidationError("coulomb_velocity", f"must be positive, got {coulomb_velocity!r}")
        self.coulomb_velocity = float(coulomb_velocity)
        self.doc = doc
        self.analytic_ik = analytic_ik
        if payload is not None:
            m, c, inertia = payload
            if not m > 0:
                raise ValidationError("payload.mass", f"must be positive (kg), got {m!r}")
            c = _arr(c, (3,), "payload.com")
            inertia = _arr(inertia, (3, 3), "payload.inertia")
            check_inertia(inertia, "payload.inertia")
            payload = (float(m), c, inertia)
        self.payload = payload
        self.n = len(self.links)
        self._build()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_dh(
        cls,
        name: str,
        dh: Sequence[DH],
        bodies: Sequence[dict[str, Any]],
        *,
        convention: Literal["standard", "modified"] = "standard",
        **kwargs: Any,
    ) -> Robot:
        """Build from DH rows and per-link body/joint data.

        ``bodies[i]`` holds the Link fields other than name/joint_type/placement/axis/frame:
        mass, com and inertia *in the DH frame {i}*, limits, friction, actuator, and an
        optional ``name``.
        """
        if convention not in ("standard", "modified"):
            raise ValidationError(
                "convention", f"must be 'standard' or 'modified', got {convention!r}"
            )
        if len(dh) != len(bodies):
            raise ValidationError(
                "bodies", f"need one entry per DH row ({len(dh)}), got {len(bodies)}"
            )
        links: list[Link] = []
        prev_out = np.eye(4)  # standard DH: fixed transform of the previous link
        for i, (row, body) in enumerate(zip(dh, bodies, strict=True)):
            jt = _JOINT_ALIASES.get(str(row.joint_type).lower())
            if jt is None:
                raise ValidationError(
                    f"dh[{i}].joint_type",
                    f"unknown joint type {row.joint_type!r}; allowed: revolute, prismatic",
                )
            if row.sign not in (1, -1, 1.0, -1.0):
                raise ValidationError(f"dh[{i}].sign", f"must be +1 or -1, got {row.sign!r}")
            for col in ("a", "alpha", "d", "theta"):  # named as written, not as links[i].frame
                v = getattr(row, col)
                if isinstance(v, bool) or not isinstance(v, int | float | np.number):
                    raise ValidationError(f"dh[{i}].{col}", f"must be a number, got {v!r}")
                if not math.isfinite(v):
                    raise ValidationError(f"dh[{i}].{col}", f"must be finite, got {float(v)!r}")
            axis = np.array([0.0, 0.0, float(row.sign)])
            # the fixed part of the joint's own transform (the offset), which commutes with
            # the joint motion about / along z
            fixed = rot_z(row.theta) @ trans(z=row.d)
            if convention == "standard":
                placement = prev_out
                out = fixed @ trans(x=row.a) @ rot_x(row.alpha)
                frame = out  # DH frame {i} in the joint frame
                prev_out = out
            else:
                placement = rot_x(row.alpha) @ trans(x=row.a) @ fixed
                frame = np.eye(4)
            R, p = frame[:3, :3], frame[:3, 3]
            b = dict(body)
            com = _arr(b.pop("com", np.zeros(3)), (3,), f"bodies[{i}].com")
            com = R @ com + p
            inertia = _arr(b.pop("inertia", np.zeros((3, 3))), (3, 3), f"bodies[{i}].inertia")
            inertia = R @ inertia @ R.T
            try:
                link = Link(
                    name=b.pop("name", f"link{i + 1}"),
                    joint_type=jt,  # type: ignore[arg-type]
                    placement=placement,
                    axis=axis,
                    com=com,
                    inertia=0.5 * (inertia + inertia.T),
                    frame=frame,
                    index=i,
                    **b,
                )
            except ValidationError as e:  # a body field: named as the caller wrote it
                head = f"links[{i}]."
                if not e.field.startswith(head):
                    raise
                msg = str(e)[len(e.field) + 2 :]
                raise ValidationError(f"bodies[{i}].{e.field[len(head) :]}", msg) from None
            links.append(link)
        robot = cls(name, links, **kwargs)
        robot.dh = tuple(dh)  # kept for display
        robot.dh_convention = convention
        return robot

    def _data(self) -> Any:
        """This thread's Pinocchio Data of :attr:`model` (scratch; created on first use)."""
        d = getattr(self._scratch, "data", None)
        if d is None:
            d = self._scratch.data = self.model.createData()
        return d

    def _data_actuated(self) -> Any:
        """This thread's Pinocchio Data of :attr:`model_actuated`."""
        d = getattr(self._scratch, "data_actuated", None)
        if d is None:
            d = self._scratch.data_actuated = self.model_actuated.createData()
        return d

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state.pop("_scratch", None)  # per-thread scratch does not travel
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
        self._scratch = threading.local()

    def _build(self) -> None:
        model = pin.Model()
        model.name = self.name
        model.gravity = pin.Motion(np.r_[self.gravity_acc, 0.0, 0.0, 0.0])
        parent = 0
        self._link_frames: list[int] = []
        for i, lk in enumerate(self.links):
            placement = lk.placement if i else self.base @ lk.placement
            jm = _joint_model(lk.joint_type, lk.axis)
            parent = model.addJoint(
                parent,
                jm,
                pin.SE3(placement),
                lk.name + "_joint",
                np.array([lk.tau_max]),
                np.array([lk.qd_max]),
                np.array([lk.q_min]),
                np.array([lk.q_max]),
            )
            model.appendBodyToJoint(
                parent, pin.Inertia(lk.mass, lk.com, lk.inertia), pin.SE3.Identity()
            )
            self._link_frames.append(
                model.addFrame(
                    pin.Frame(lk.name, parent, pin.SE3(lk.frame), pin.FrameType.OP_FRAME)
                )
            )
        last = self.links[-1]
        tool_in_joint = last.frame @ self.tool
        self._tool_frame = model.addFrame(
            pin.Frame("tool", parent, pin.SE3(tool_in_joint), pin.FrameType.OP_FRAME)
        )
        self._tool_in_joint = tool_in_joint
        if self.payload is not None:
            m, c, inertia = self.payload
            model.appendBodyToJoint(parent, pin.Inertia(m, c, inertia), pin.SE3(tool_in_joint))
        self.model = model
        # plant model: rotor inertia reflected through the gears, as Pinocchio armature
        self.model_actuated = model.copy()
        self.model_actuated.armature = self.reflected_inertia.copy()
        # Pinocchio's Data is scratch memory: the Robot keeps its Models only, and each
        # thread that calls its methods gets Data of its own (pin.Model.createData() for
        # your own calls into Pinocchio)
        self._scratch = threading.local()

        self.Fv = np.array([lk.Fv for lk in self.links])
        self.Fc_pos = np.array([lk.Fc_pos for lk in self.links])
        self.Fc_neg = np.array([lk.Fc_neg for lk in self.links])
        self._has_friction = bool(np.any(self.Fv) or np.any(self.Fc_pos) or np.any(self.Fc_neg))
        self._ivs = 1.0 / self.coulomb_velocity
        self.q_min = np.array([lk.q_min for lk in self.links])
        self.q_max = np.array([lk.q_max for lk in self.links])
        self.qd_max = np.array([lk.qd_max for lk in self.links])
        self.tau_max = np.array([lk.tau_max for lk in self.links])
        self.joint_types = tuple(lk.joint_type for lk in self.links)
        for a in (
            self.Fv,
            self.Fc_pos,
            self.Fc_neg,
            self.q_min,
            self.q_max,
            self.qd_max,
            self.tau_max,
        ):
            a.setflags(write=False)

    # ------------------------------------------------------------------ description
    @property
    def actuators(self) -> tuple[Actuator | None, ...]:
        return tuple(lk.actuator for lk in self.links)

    @property
    def has_motors(self) -> bool:
        return all(a is not None for a in self.actuators)

    @property
    def reflected_inertia(self) -> np.ndarray:
        """N^2 Jm per joint (0 where there is no actuator)."""
        return np.array([0.0 if a is None else a.reflected_inertia for a in self.actuators])

    def __repr__(self) -> str:
        kinds = "".join("R" if t == "revolute" else "P" for t in self.joint_types)
        return f"Robot({self.name!r}, n={self.n}, joints={kinds})"

    def _rebuild(self, **changes: Any) -> Robot:
        kw: dict[str, Any] = dict(
            gravity=self.gravity_acc,
            tool=self.tool,
            base=self.base,
            coulomb_velocity=self.coulomb_velocity,
            doc=self.doc,
            analytic_ik=self.analytic_ik,
            payload=self.payload,
        )
        links = changes.pop("links", self.links)
        name = changes.pop("name", self.name)
        kw.update(changes)
        r = Robot(name, links, **kw)
        for attr in ("dh", "dh_convention", "source"):
            if hasattr(self, attr):
                setattr(r, attr, getattr(self, attr))
        return r

    def with_payload(
        self,
        mass: float,
        com: Sequence[float] = (0.0, 0.0, 0.0),
        inertia: np.ndarray | None = None,
    ) -> Robot:
        """A new robot carrying a rigid payload at the tool (com in the tool frame,
        inertia about the com in tool axes). ``mass = 0`` returns the robot unloaded."""
        if mass == 0:
            return self._rebuild(payload=None)
        inertia = np.zeros((3, 3)) if inertia is None else inertia
        return self._rebuild(payload=(mass, np.asarray(com, float), np.asarray(inertia, float)))

    def perturbed(
        self,
        *,
        mass: float | Sequence[float] = 1.0,
        inertia: float | Sequence[float] = 1.0,
        com: float | Sequence[float] = 1.0,
        friction: float | Sequence[float] = 1.0,
        name: str | None = None,
    ) -> Robot:
        """A new robot with link masses, inertias, com offsets and friction scaled
        (scalars or one factor per link), e.g. ``perturbed(inertia=1.1)`` for a controller
        model whose inertias are 10 % high."""

        def per_link(v: float | Sequence[float], f: str) -> np.ndarray:
            a = np.broadcast_to(np.asarray(v, float), (self.n,)).copy()
            if np.any(a <= 0) and f != "com":
                raise ValidationError(
                    f"perturbed.{f}", f"scale factors must be positive, got {a.tolist()}"
                )
            return a

        sm, si, sc, sf = (
            per_link(v, f)
            for v, f in ((mass, "mass"), (inertia, "inertia"), (com, "com"), (friction, "friction"))
        )
        links = [
            replace(
                lk,
                mass=lk.mass * sm[i],
                inertia=lk.inertia * si[i],
                com=lk.com * sc[i],
                Fv=lk.Fv * sf[i],
                Fc_pos=lk.Fc_pos * sf[i],
                Fc_neg=lk.Fc_neg * sf[i],
            )
            for i, lk in enumerate(self.links)
        ]
        return self._rebuild(links=links, name=name or f"{self.name} (perturbed)")

    # ------------------------------------------------------------------ dynamics
    def _check_q(self, q: np.ndarray, name: str = "q") -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.n,):
            raise ValidationError(name, f"must have shape ({self.n},), got {q.shape}")
        return q

    def _bad_input(self, exc: Exception, **args: Any) -> Exception:
        """Pinocchio refused the call: name the argument that is not n numbers (the
        successful path pays nothing for this; Pinocchio checks the sizes itself)."""
        for name, v in args.items():
            a = np.asarray(v)
            if a.shape != (self.n,) or not np.issubdtype(a.dtype, np.number):
                return ValidationError(name, f"must be {self.n} numbers, got shape {a.shape}")
        return ValidationError(
            ", ".join(args), f"rejected by Pinocchio: {str(exc).splitlines()[-1]}"
        )

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """M(q), link side (no rotor inertia), symmetric positive definite (CRBA)."""
        try:
            return pin.crba(self.model, self._data(), q)
        except (ValueError, TypeError, RuntimeError) as exc:
            raise self._bad_input(exc, q=q) from None

    def coriolis(self, q: np.ndarray, qd: np.ndarray) -> np.ndarray:
        """C(q, qd) with C qd the Coriolis and centrifugal torques; dM/dt - 2C is
        skew-symmetric (Pinocchio's Christoffel-consistent factorization)."""
        try:
            return pin.computeCoriolisMatrix(self.model, self._data(), q, qd)
        except (ValueError, TypeError, RuntimeError) as exc:
            raise self._bad_input(exc, q=q, qd=qd) from None

    def gravity(self, q: np.ndarray) -> np.ndarray:
        """g(q), the joint torques that balance gravity (``gravity_acc`` is the vector g)."""
        try:
            return pin.computeGeneralizedGravity(self.model, self._data(), q)
        except (ValueError, TypeError, RuntimeError) as exc:
            raise self._bad_input(exc, q=q) from None

    def friction(self, qd: np.ndarray) -> np.ndarray:
        """F(qd) = Fv qd + Fc(sign qd) tanh(qd / coulomb_velocity), per joint
        (:func:`armbench.model.terms.friction`)."""
        out = np.zeros(self.n)
        self._add_friction(out, 1.0, qd)
        return out

    def _add_friction(self, tau: np.ndarray, sign: float, qd: np.ndarray) -> None:
        if not (type(qd) is np.ndarray and qd.dtype == np.float64 and qd.shape == (self.n,)):
            qd = self._check_q(qd, "qd")
        add_friction(tau, sign, qd, self.Fv, self.Fc_pos, self.Fc_neg, self._ivs)

    def inverse_dynamics(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """tau = M qdd + C qd + g + F(qd) (RNEA plus friction)."""
        try:
            tau = pin.rnea(self.model, self._data(), q, qd, qdd)
        except (ValueError, TypeError, RuntimeError) as exc:
            raise self._bad_input(exc, q=q, qd=qd, qdd=qdd) from None
        if self._has_friction:
            self._add_friction(tau, 1.0, qd)
        return tau

    def forward_dynamics(self, q: np.ndarray, qd: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """qdd = M^-1 (tau - C qd - g - F(qd)) (ABA)."""
        if self._has_friction:
            tau = np.array(self._check_q(tau, "tau"), dtype=float)
            self._add_friction(tau, -1.0, qd)
        try:
            return pin.aba(self.model, self._data(), q, qd, tau)
        except (ValueError, TypeError, RuntimeError) as exc:
            raise self._bad_input(exc, q=q, qd=qd, tau=tau) from None

    def regressor(self, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray) -> np.ndarray:
        """Y(q, qd, qdd), n x 10n, with Y @ inertial_parameters() = M qdd + C qd + g
        (rigid body, no friction). Per link the 10 parameters are Pinocchio's
        (m, m c_x, m c_y, m c_z, Ixx, Ixy, Iyy, Ixz, Iyz, Izz) about the joint-frame origin."""
        try:
            return pin.computeJointTorqueRegressor(self.model, self._data(), q, qd, qdd)
        except (ValueError, TypeError, RuntimeError) as exc:
            raise self._bad_input(exc, q=q, qd=qd, qdd=qdd) from None

    def inertial_parameters(self) -> np.ndarray:
        """The 10n-vector of link inertial parameters matching :meth:`regressor`
        (a payload is lumped into the last link)."""
        return np.concatenate(
            [self.model.inertias[j].toDynamicParameters() for j in range(1, self.n + 1)]
        )

    def kinetic_energy(self, q: np.ndarray, qd: np.ndarray, *, rotors: bool = False) -> float:
        m, d = (
            (self.model_actuated, self._data_actuated()) if rotors else (self.model, self._data())
        )
        e = pin.computeKineticEnergy(m, d, q, qd)
        if rotors:  # armature energy is not in Pinocchio's kinetic energy
            e += 0.5 * float(np.dot(self.model_actuated.armature * qd, qd))
        return float(e)

    def potential_energy(self, q: np.ndarray) -> float:
        return float(pin.computePotentialEnergy(self.model, self._data(), q))

    # ------------------------------------------------------------------ kinematics
    def fk(self, q: np.ndarray, *, all_frames: bool = False) -> np.ndarray | list[np.ndarray]:
        """Tool pose (4x4 in the base/world frame); with ``all_frames`` the list of every
        link frame (e.g. the standard-DH frames {1}..{n}) followed by the tool pose."""
        q = self._check_q(q)
        pin.framesForwardKinematics(self.model, self._data(), q)
        if all_frames:
            ids = [*self._link_frames, self._tool_frame]
            return [self._data().oMf[i].homogeneous.copy() for i in ids]
        return self._data().oMf[self._tool_frame].homogeneous.copy()

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """Geometric Jacobian of the tool, 6 x n, base frame: rows 0-2 the linear velocity
        of the tool origin, rows 3-5 the angular velocity."""
        q = self._check_q(q)
        return pin.computeFrameJacobian(
            self.model, self._data(), q, self._tool_frame, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )

    def reach(self) -> float:
        """An upper bound on the distance from the first joint's origin to the tool."""
        r = 0.0
        for i, lk in enumerate(self.links[1:], start=1):
            r += float(np.linalg.norm(lk.placement[:3, 3]))
            if self.links[i - 1].joint_type == "prismatic":
                r += max(abs(self.links[i - 1].q_min), abs(self.links[i - 1].q_max))
        r += float(np.linalg.norm(self._tool_in_joint[:3, 3]))
        if self.links[-1].joint_type == "prismatic":
            r += max(abs(self.links[-1].q_min), abs(self.links[-1].q_max))
        return r

    def ik(
        self,
        target: np.ndarray,
        q0: np.ndarray | None = None,
        *,
        branch: str | None = None,
        tol: float = 1e-10,
        max_iter: int = 200,
        damping: float = 1e-3,
    ) -> np.ndarray:
        """Inverse kinematics: joint angles placing the tool at ``target``.

        ``target`` is a 3-vector (tool position) or a 4x4 pose. Arms with an analytic
        solution (SCORBOT, planar 2-link) use it, with ``branch`` choosing the elbow
        ("up"/"down"); others use damped least squares from ``q0`` (Siciliano Eq. 3.84),
        position only when a 3-vector is given. Raises UnreachableError naming the target
        and the reach; warns SingularityWarning near a singularity.
        """
        target = np.asarray(target, dtype=float)
        if target.shape not in ((3,), (4, 4)):
            raise ValidationError(
                "target", f"must be a 3-vector or a 4x4 pose, got shape {target.shape}"
            )
        if self.analytic_ik is not None and target.shape == (3,):
            return self.analytic_ik(self, target, q0=q0, branch=branch)
        return self.ik_numeric(target, q0, tol=tol, max_iter=max_iter, damping=damping)

    def ik_numeric(
        self,
        target: np.ndarray,
        q0: np.ndarray | None = None,
        *,
        tol: float = 1e-10,
        max_iter: int = 200,
        damping: float = 1e-3,
    ) -> np.ndarray:
        """Damped least-squares IK (Levenberg-Marquardt style, adaptive damping)."""
        target = np.asarray(target, dtype=float)
        pos_only = target.shape == (3,)
        q = np.clip(
            pin.neutral(self.model) if q0 is None else np.array(q0, float), self.q_min, self.q_max
        )
        p_goal = target if pos_only else target[:3, 3]
        if np.linalg.norm(
            p_goal - self.base[:3, 3] - self.links[0].placement[:3, 3]
        ) > self.reach() * (1 + 1e-9):
            raise UnreachableError(
                f"IK target {np.round(p_goal, 6).tolist()} m is beyond the reach "
                f"{self.reach():.4g} m of {self.name}"
            )
        goal = None if pos_only else pin.SE3(target)
        lam = damping
        err_norm = np.inf
        for _ in range(max_iter):
            pin.framesForwardKinematics(self.model, self._data(), q)
            T = self._data().oMf[self._tool_frame]
            if pos_only:
                err = p_goal - T.translation
                J = self.jacobian(q)[:3]
            else:
                assert goal is not None
                # error in the world-aligned frame: position and orientation (log map)
                err = np.r_[
                    goal.translation - T.translation,
                    T.rotation @ pin.log3(T.rotation.T @ goal.rotation),
                ]
                J = self.jacobian(q)
            err_norm = float(np.linalg.norm(err))
            if err_norm < tol:
                break
            JJt = J @ J.T
            dq = J.T @ np.linalg.solve(JJt + lam * lam * np.eye(len(err)), err)
            q_new = np.clip(q + dq, self.q_min, self.q_max)
            pin.framesForwardKinematics(self.model, self._data(), q_new)
            T2 = self._data().oMf[self._tool_frame]
            e2 = p_goal - T2.translation if pos_only else None
            if e2 is not None and np.linalg.norm(e2) > err_norm:
                lam = min(lam * 4, 1.0)
            else:
                lam = max(lam / 2, 1e-6)
            q = q_new
        if err_norm > max(tol * 1e4, 1e-6):
            raise UnreachableError(
                f"IK did not reach target {np.round(p_goal, 6).tolist()} m on {self.name} "
                f"(residual {err_norm:.3g}, reach {self.reach():.4g} m, within joint limits)"
            )
        s = np.linalg.svd(self.jacobian(q)[:3] if pos_only else self.jacobian(q), compute_uv=False)
        if s[-1] < 1e-6 * max(s[0], 1e-12):
            warnings.warn(
                f"IK solution for {self.name} is near a singularity (sigma_min = {s[-1]:.2e})",
                SingularityWarning,
                stacklevel=2,
            )
        return q


def _joint_model(joint_type: str, axis: np.ndarray) -> Any:
    ax = np.round(axis, 12)
    for k, name in enumerate("XYZ"):
        e = np.zeros(3)
        e[k] = 1.0
        if np.allclose(ax, e):
            return getattr(
                pin, ("JointModelR" if joint_type == "revolute" else "JointModelP") + name
            )()
    if joint_type == "revolute":
        return pin.JointModelRevoluteUnaligned(*axis)
    return pin.JointModelPrismaticUnaligned(*axis)
