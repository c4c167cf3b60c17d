"""The compiled-law contract: a controller written as one numba kernel.

A law derives from :class:`KernelController` and declares two things: its ``kernel`` (a
function compiled with :func:`armbench.util.jit.njit`) and, in
:meth:`~KernelController.kernel_init`, the constants the kernel reads (fixed for a run) and
the memory it updates, for the run a :class:`~armbench.control.base.SimContext` describes.
The base supplies everything else: the Python
``step``, ``compiled_step`` (the loop's whole-run fast path), ``copy_state``, the run state.
Both paths call the same kernel, so they are one code.

The kernel's signature is the same for every law::

    kernel(p, m, k, t, Ts, y, F, ref, u)

    p    the law's parameters: a NamedTuple of arrays and scalars (a wrapper's holds its
         inner laws' as fields), fixed for the run
    m    the law's memory: a NamedTuple (or tuple) of arrays, updated in place; a flag that
         changes during a run is a one-element array
    k    the loop sample index (int); t = its time [s]; Ts the controller period [s]
    y    the measurement, a record array (n,) with fields q, qd, qdd (:data:`MEASUREMENT`):
         ``y[j].q`` or ``y.q[j]``
    F    the wrist force sensor's reading (3,) [N] in the base frame; zeros without contact
    ref  the reference window, a record array (preview + 1, n) with fields q, qd, qdd
         (:data:`REFERENCE`): ``ref[0]`` is this sample's, ``ref[i]`` the one i loop samples
         ahead (the run's reference is padded with its last value, so every row exists)
    u    the command (n,), written by the kernel: torques [N m] or voltages [V]

The kernel allocates nothing it keeps (scratch arrays belong in the memory, made once by
``kernel_init``) and returns nothing; a failure it cannot recover from shows as a
non-finite ``u``, which the loop reports with the time and joint.

Composition fuses kernels. A wrapper (the voltage drive, two-level control, the rule-based
supervisor) writes its kernel as a template that calls its inner laws by global names and
returns :func:`armbench.util.jit.bind` of it from :meth:`KernelController.kernel_fn`; its
parameters and memory hold the inner laws' as fields. The loop then runs the whole stack in
one compiled call.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from armbench.control.base import CompiledStep, Controller, Measurement, Reference, SimContext

__all__ = [
    "KernelController",
    "KernelState",
    "KernelWrapper",
    "MEASUREMENT",
    "REFERENCE",
    "reference_table",
    "copy_tree",
]

f8 = np.float64
MEASUREMENT = np.dtype([("q", f8), ("qd", f8), ("qdd", f8)])  # what the controller sees
REFERENCE = np.dtype([("q", f8), ("qd", f8), ("qdd", f8)])  # the desired motion, per joint


def reference_table(ref_q: np.ndarray, ref_qd: np.ndarray, ref_qdd: np.ndarray) -> np.ndarray:
    """The run's reference as one read-only record array (K, n) of :data:`REFERENCE`."""
    out = np.empty(np.shape(ref_q), REFERENCE)
    out["q"], out["qd"], out["qdd"] = ref_q, ref_qd, ref_qdd
    out.setflags(write=False)
    return out


def copy_tree(x: Any) -> Any:
    """An independent copy of a memory: arrays copied, (named) tuples rebuilt, the rest
    shared."""
    if isinstance(x, np.ndarray):
        return x.copy()
    if isinstance(x, tuple):
        items = [copy_tree(v) for v in x]
        return type(x)(*items) if hasattr(x, "_fields") else tuple(items)
    return x


@dataclass
class KernelState:
    """The run state of a :class:`KernelController`: its parameters and memory (the
    kernel's ``p`` and ``m``), the run's reference table (the Python step's preview) and the
    Python step's buffers (measurement record, reference window)."""

    params: Any
    memory: Any
    fn: Any
    ref: np.ndarray
    y: np.ndarray
    window: np.ndarray


@dataclass(frozen=True, eq=False)
class KernelController(Controller):
    """Base of a law written as one compiled kernel (module doc).

    Class attributes: ``kernel``, the compiled function; ``preview``, how many loop samples
    of reference past the current one the kernel reads (0: ``ref[0]`` only). A subclass
    implements :meth:`kernel_init`.
    """

    kernel: ClassVar[Any] = None
    preview: ClassVar[int] = 0

    @abstractmethod
    def kernel_init(self, ctx: SimContext) -> tuple[Any, Any]:
        """The kernel's ``(p, m)`` for a run of ``ctx``: its parameters (checked against
        ``ctx.n``: ValidationError naming the field) and its memory at the start (a law
        that remembers nothing returns ``(np.zeros(1),)``, numba's smallest tuple)."""

    def kernel_fn(self) -> Any:
        """The compiled function the loop calls (a wrapper's: its fused kernel)."""
        return type(self).kernel

    def window_rows(self) -> int:
        """Rows of the reference window the kernel reads: 1 + its preview."""
        return 1 + self.preview

    # ------------------------------------------------------------------ supplied
    def init_state(self, ctx: SimContext) -> KernelState:
        params, memory = self.kernel_init(ctx)
        ref = getattr(ctx, "ref", None)
        if ref is None:
            ref = reference_table(ctx.ref_q, ctx.ref_qd, ctx.ref_qdd)
        return KernelState(
            params=params,
            memory=memory,
            fn=self.kernel_fn(),
            ref=ref,
            y=np.zeros(ctx.n, MEASUREMENT),
            window=np.zeros((self.window_rows(), ctx.n), REFERENCE),
        )

    def step(self, state: KernelState, t: float, y: Measurement, r: Reference) -> np.ndarray:
        """The kernel on this sample: ``r`` is the current reference (row 0 of the window),
        the rows ahead come from the run's reference table."""
        yr, w = state.y, state.window
        yr["q"], yr["qd"], yr["qdd"] = y.q, y.qd, y.qdd
        w0 = w[0]
        w0["q"], w0["qd"], w0["qdd"] = r.q, r.qd, r.qdd
        rows = w.shape[0]
        if rows > 1:
            ref = state.ref
            last = ref.shape[0] - 1
            idx = np.minimum(np.arange(r.k + 1, r.k + rows), last)
            w[1:] = ref[idx]
        u = np.empty(yr.size)
        F = y.F if y.F.dtype == f8 and y.F.flags.c_contiguous else np.ascontiguousarray(y.F, f8)
        state.fn(state.params, state.memory, r.k, t, self.Ts, yr, F, w, u)
        return u

    def compiled_step(self, state: KernelState) -> CompiledStep | None:
        return CompiledStep(state.fn, state.params, state.memory)

    def copy_state(self, state: KernelState) -> KernelState:
        return KernelState(
            params=state.params,
            memory=copy_tree(state.memory),
            fn=state.fn,
            ref=state.ref,
            y=state.y.copy(),
            window=state.window.copy(),
        )

    def part(self, state: KernelState, name: str) -> KernelState:
        """The run state of the inner law ``name`` of a fused wrapper's state: its fields
        of the wrapper's parameters and memory (so the inner law's ``stats`` read it)."""
        return KernelState(
            params=getattr(state.params, name),
            memory=getattr(state.memory, name),
            fn=None,
            ref=state.ref,
            y=state.y,
            window=state.window,
        )


@dataclass(frozen=True, eq=False)
class KernelWrapper(KernelController):
    """A law around inner laws (the voltage drive, two-level control, the supervisor).

    When every inner law is a :class:`KernelController` the wrapper is one: its
    :meth:`kernel_fn` binds the inner kernels into its template
    (:func:`armbench.util.jit.bind`) and the loop runs the stack in one compiled call. An
    inner law with a Python step only (MPC, a law being tried out) makes the wrapper run on
    the Python path through :meth:`python_init` and :meth:`python_step`, which call the
    same compiled functions for the wrapper's own rule, so its law is written once.
    Subclasses list their inner laws in :meth:`inners`."""

    def inners(self) -> tuple[Controller, ...]:
        raise NotImplementedError(f"{type(self).__name__}.inners")

    @property
    def fused(self) -> bool:
        """Whether every inner law is compiled (then so is the wrapper)."""
        return all(isinstance(c, KernelController) for c in self.inners())

    def window_rows(self) -> int:
        rows = [1 + self.preview]
        rows += [c.window_rows() for c in self.inners() if isinstance(c, KernelController)]
        return max(rows)

    def python_init(self, ctx: SimContext) -> Any:
        raise NotImplementedError(f"{type(self).__name__}.python_init")

    def python_step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        raise NotImplementedError(f"{type(self).__name__}.python_step")

    def init_state(self, ctx: SimContext) -> Any:
        return super().init_state(ctx) if self.fused else self.python_init(ctx)

    def step(self, state: Any, t: float, y: Measurement, r: Reference) -> np.ndarray:
        if self.fused:
            return super().step(state, t, y, r)
        return self.python_step(state, t, y, r)

    def compiled_step(self, state: Any) -> CompiledStep | None:
        return super().compiled_step(state) if self.fused else None

    def python_copy(self, state: Any) -> Any:
        """An independent copy of a Python-path state (default: a deep copy)."""
        import copy

        return copy.deepcopy(state)

    def copy_state(self, state: Any) -> Any:
        return super().copy_state(state) if self.fused else self.python_copy(state)
