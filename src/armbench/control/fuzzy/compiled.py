"""The Mamdani inference of :class:`armbench.control.fuzzy.MamdaniSystem`, compiled: the
fuzzy controller's exact mode in its kernel.

:func:`pack` lays one system per joint out as padded arrays once per run
(:class:`MamdaniTables`: each input's membership functions, the rules, the operators, the
output terms sampled on the output grid, the centroid weights); :func:`infer` evaluates
system j at joint j's inputs, for every joint in one call, with the scratch memory of
:class:`MamdaniScratch` (allocated once, by :func:`scratch`). The Python engine stays the
reference: :func:`infer` follows :meth:`MamdaniSystem.evaluate` operation for operation
(clipping, analytic memberships, AND/OR, accumulation, min/prod implication, max
aggregation on the grid plus the points where a clipped term reaches its cut level, then
centroid, bisector or mean of maximum of that piecewise-linear set), so the two agree to
round-off: only the order of a few sums differs (tests/test_fuzzy.py asserts 1e-12 V).

Where the engine raises (a NaN input, an input no rule covers: "the rule base has a gap")
:func:`infer` gives NaN, which the simulation loop reports as a non-finite command with
its time and joint.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from armbench.control.fuzzy.engine import Gaussian, MamdaniSystem, Triangular
from armbench.util.errors import ValidationError
from armbench.util.jit import njit

__all__ = ["DEFUZZ_CODES", "MamdaniScratch", "MamdaniTables", "infer", "pack", "scratch"]

#: The kernel's code of each defuzzification method.
DEFUZZ_CODES = {"centroid": 0, "bisector": 1, "mom": 2}


class MamdaniTables(NamedTuple):
    """n Mamdani systems (row j: joint j's) as arrays padded to the largest system; every
    system has the same number k of inputs. Sizes: T terms per input, R rules, K output
    terms, N output points (at most)."""

    lo: np.ndarray  # (n, k) input universes: inputs are clipped to [lo, hi]
    hi: np.ndarray
    n_terms: np.ndarray  # (n, k) int64
    gauss: np.ndarray  # (n, k, T) bool: Gaussian (par = mean, sigma), else a trapezoid
    par: np.ndarray  # (n, k, T, 4) trapezoid a <= b <= c <= d (a triangle has b = c)
    n_rules: np.ndarray  # (n,) int64
    rule_term: np.ndarray  # (n, R, k) int64: the term each rule asks of each input, -1 any
    rule_or: np.ndarray  # (n, R) bool: conditions joined by OR (else AND)
    rule_out: np.ndarray  # (n, R) int64: the consequent term
    and_prod: np.ndarray  # (n,) bool: AND = product (else min)
    or_probor: np.ndarray  # (n,) bool: OR = probabilistic sum (else max)
    acc_sum: np.ndarray  # (n,) bool: rules sharing a consequent add, bounded at 1 (else max)
    imp_prod: np.ndarray  # (n,) bool: Larsen implication, scaled terms (else clipped)
    defuzz: np.ndarray  # (n,) int64: DEFUZZ_CODES
    n_out: np.ndarray  # (n,) int64: K_j output terms
    n_y: np.ndarray  # (n,) int64: N_j output points
    y: np.ndarray  # (n, N) the output grid
    M: np.ndarray  # (n, K, N) the output terms sampled on it
    mmax: np.ndarray  # (n, K) each term's largest sample
    peak: np.ndarray  # (n, K) int64 where it is first reached (terms are unimodal)
    support: np.ndarray  # (n, K, 2) int64 grid points beyond which the term is 0, +-1
    w_area: np.ndarray  # (n, N) area and first moment of the sampled set are linear in it
    w_moment: np.ndarray


class MamdaniScratch(NamedTuple):
    """Scratch memory of :func:`infer`, shared by the joints (evaluated one after another)."""

    mu: np.ndarray  # (k, T) memberships of the current input
    cut: np.ndarray  # (K,) cut level of each output term
    g: np.ndarray  # (N,) the aggregated set on the grid
    pt_cell: np.ndarray  # (2K,) int64: the points where clipped terms reach their cut:
    pt_x: np.ndarray  # (2K,) cell, abscissa and aggregate value, sorted
    pt_g: np.ndarray  # (2K,)
    ax: np.ndarray  # (N + 2K,) grid and points merged (bisector, mean of maximum)
    ag: np.ndarray  # (N + 2K,)


def pack(systems: Sequence[MamdaniSystem]) -> MamdaniTables:
    """The arrays :func:`infer` reads, for one system per joint (all with k inputs)."""
    n = len(systems)
    k = len(systems[0].inputs)
    if any(len(s.inputs) != k for s in systems):
        raise ValidationError(
            "systems", f"must all take {k} inputs, got {[len(s.inputs) for s in systems]}"
        )
    T = max(len(v.terms) for s in systems for v in s.inputs)
    R = max(len(s.rules) for s in systems)
    K = max(len(s.output.terms) for s in systems)
    N = max(s.resolution for s in systems)
    tab = MamdaniTables(
        lo=np.zeros((n, k)), hi=np.zeros((n, k)), n_terms=np.zeros((n, k), np.int64),
        gauss=np.zeros((n, k, T), np.bool_), par=np.zeros((n, k, T, 4)),
        n_rules=np.zeros(n, np.int64), rule_term=np.full((n, R, k), -1, np.int64),
        rule_or=np.zeros((n, R), np.bool_), rule_out=np.zeros((n, R), np.int64),
        and_prod=np.zeros(n, np.bool_), or_probor=np.zeros(n, np.bool_),
        acc_sum=np.zeros(n, np.bool_), imp_prod=np.zeros(n, np.bool_),
        defuzz=np.zeros(n, np.int64), n_out=np.zeros(n, np.int64), n_y=np.zeros(n, np.int64),
        y=np.zeros((n, N)), M=np.zeros((n, K, N)), mmax=np.zeros((n, K)),
        peak=np.zeros((n, K), np.int64), support=np.zeros((n, K, 2), np.int64),
        w_area=np.zeros((n, N)), w_moment=np.zeros((n, N)),
    )  # fmt: skip
    for j, s in enumerate(systems):
        for d, v in enumerate(s.inputs):
            tab.lo[j, d], tab.hi[j, d] = v.universe
            tab.n_terms[j, d] = len(v.terms)
            for t, mf in enumerate(v.terms.values()):
                if isinstance(mf, Gaussian):
                    tab.gauss[j, d, t] = True
                    tab.par[j, d, t, :2] = mf.mean, mf.sigma
                elif isinstance(mf, Triangular):  # the trapezoid (a, b, b, c): same value
                    tab.par[j, d, t] = mf.a, mf.b, mf.b, mf.c
                else:
                    tab.par[j, d, t] = mf.a, mf.b, mf.c, mf.d
        names = [v.name for v in s.inputs]
        out_terms = s.output.term_names
        tab.n_rules[j] = len(s.rules)
        for r, rule in enumerate(s.rules):
            for var, term in rule.antecedent:
                d = names.index(var)
                tab.rule_term[j, r, d] = s.inputs[d].term_names.index(term)
            tab.rule_or[j, r] = rule.connective == "or"
            tab.rule_out[j, r] = out_terms.index(rule.consequent)
        tab.and_prod[j] = s.and_op == "prod"
        tab.or_probor[j] = s.or_op == "probor"
        tab.acc_sum[j] = s.accumulation == "sum"
        tab.imp_prod[j] = s.implication == "prod"
        tab.defuzz[j] = DEFUZZ_CODES[s.defuzz]
        # The engine's own sampled terms and centroid weights, so both integrate the same set.
        Mj, Nj = s._M, s.resolution
        Kj = Mj.shape[0]
        tab.n_out[j], tab.n_y[j] = Kj, Nj
        tab.y[j, :Nj] = s.y
        tab.M[j, :Kj, :Nj] = Mj
        tab.mmax[j, :Kj] = Mj.max(axis=1)
        tab.peak[j, :Kj] = Mj.argmax(axis=1)
        for q in range(Kj):
            nz = np.flatnonzero(Mj[q] > 0.0)
            tab.support[j, q] = max(nz[0] - 1, 0), min(nz[-1] + 1, Nj - 1)
        tab.w_area[j, :Nj], tab.w_moment[j, :Nj] = s._w[:, 0], s._w[:, 1]
    for a in tab:
        a.setflags(write=False)
    return tab


def scratch(tab: MamdaniTables) -> MamdaniScratch:
    """Scratch memory for :func:`infer` on ``tab`` (once per run)."""
    k, T = tab.par.shape[1:3]
    K, N = tab.M.shape[1:]
    return MamdaniScratch(
        mu=np.zeros((k, T)), cut=np.zeros(K), g=np.zeros(N),
        pt_cell=np.zeros(2 * K, np.int64), pt_x=np.zeros(2 * K), pt_g=np.zeros(2 * K),
        ax=np.zeros(N + 2 * K), ag=np.zeros(N + 2 * K),
    )  # fmt: skip


@njit
def _membership(gauss, a, b, c, d, x):  # pragma: no cover - numba
    """The engine's ``value`` of a Gaussian (mean a, sigma b) or trapezoid (Triangular as
    (a, b, b, c))."""
    if gauss:
        z = (x - a) / b
        return math.exp(-0.5 * z * z)
    if x < a or x > d:
        return 0.0
    if x < b:
        return (x - a) / (b - a)
    if x > c:
        return (d - x) / (d - c)
    return 1.0


# The helpers take the arrays they read, not the tables: numba passes a tuple argument
# member by member, and the whole tables per call would cost more than the arithmetic.


@njit
def _cuts(mu, cut, terms, is_or, out, n_rules, prod, probor, acc_sum, j, K):  # pragma: no cover
    """Cut level of each output term from the memberships ``mu`` (engine _cuts_point:
    every rule, a zero membership adds nothing to a max or a sum)."""
    nk = mu.shape[0]
    for q in range(K):
        cut[q] = 0.0
    for r in range(n_rules):
        if is_or[j, r]:
            if probor:
                p = 1.0
                for d in range(nk):
                    t = terms[j, r, d]
                    if t >= 0:
                        p *= 1.0 - mu[d, t]
                f = 1.0 - p
            else:
                f = 0.0
                for d in range(nk):
                    t = terms[j, r, d]
                    if t >= 0 and mu[d, t] > f:
                        f = mu[d, t]
        else:
            f = 1.0
            for d in range(nk):
                t = terms[j, r, d]
                if t >= 0:
                    m = mu[d, t]
                    f = f * m if prod else (m if m < f else f)
        o = out[j, r]
        if acc_sum:
            cut[o] += f
        elif f > cut[o]:
            cut[o] = f
    if acc_sum:
        for q in range(K):
            if cut[q] > 1.0:
                cut[q] = 1.0


@njit
def _bisect_left(M, j, q, lo, hi, c, rev, last):  # pragma: no cover - numba
    """bisect_left(a, c) on a = M[j, q, lo:hi] (``rev``: on a = M[j, q, last::-1][:hi])."""
    while lo < hi:
        mid = (lo + hi) // 2
        v = M[j, q, last - mid] if rev else M[j, q, mid]
        if v < c:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit
def _cut_points(M, y, mmax, peak, cut, cells, xs, gs, j, K, N):  # pragma: no cover - numba
    """The engine's extra vertices of the clipped set (_aggregate_point): where each clipped
    term reaches its cut level, with the aggregate there, into (cells, xs, gs) sorted by
    (cell, x, value); returns their count."""
    npt = 0
    for q in range(K):
        c = cut[q]
        if not c > 0.0 or c >= mmax[j, q]:
            continue  # not firing, or not clipped: no new kink
        pk = peak[j, q]
        first = _bisect_left(M, j, q, 0, pk + 1, c, False, 0)
        last = N - 1 - _bisect_left(M, j, q, 0, N - pk, c, True, N - 1)
        for side in range(2):
            i = first - 1 if side == 0 else last
            if i < 0 or i >= N - 1:
                continue
            m0 = M[j, q, i]
            yi = y[j, i]
            h = y[j, i + 1] - yi
            xc = yi + (c - m0) * h / (M[j, q, i + 1] - m0)  # the engine's (skfuzzy's) form
            t = (xc - yi) / h
            gc = c  # term q sits exactly at its cut here
            for r in range(K):
                if r != q:  # a term zero on the cell gives 0 here, as the engine's skip
                    v = M[j, r, i] + t * (M[j, r, i + 1] - M[j, r, i])
                    if v > cut[r]:
                        v = cut[r]
                    if v > gc:
                        gc = v
            p = npt  # insertion sort: at most 2K points
            while p > 0 and (
                cells[p - 1] > i
                or (cells[p - 1] == i and (xs[p - 1] > xc or (xs[p - 1] == xc and gs[p - 1] > gc)))
            ):
                cells[p], xs[p], gs[p] = cells[p - 1], xs[p - 1], gs[p - 1]
                p -= 1
            cells[p], xs[p], gs[p] = i, xc, gc
            npt += 1
    return npt


@njit
def _centroid(y, g, w_area, w_moment, cells, xs, gs, npt, j, i0, i1):  # pragma: no cover
    """Centroid of the aggregate: the grid part (linear in g, zero outside [i0, i1]) plus
    the triangle each inserted vertex adds (engine _defuzz_point); NaN for an empty set."""
    area, moment = 0.0, 0.0
    for i in range(i0, i1 + 1):
        area += g[i] * w_area[j, i]
        moment += g[i] * w_moment[j, i]
    cell = -1
    xl, gl, xr, gr = 0.0, 0.0, 0.0, 0.0
    for p in range(npt):
        # Inserting vertex (xc, gc) into the piece (xl, gl)-(xr, gr) adds the signed
        # triangle between them: area h (gc - chord) / 2, centroid (xl + xc + xr) / 3.
        i, xc, gc = cells[p], xs[p], gs[p]
        if i != cell:
            cell, xl, gl = i, y[j, i], g[i]
            xr, gr = y[j, i + 1], g[i + 1]
        w = xr - xl
        da = 0.5 * w * (gc - gl - (gr - gl) * (xc - xl) / w)
        area += da
        moment += da * (xl + xc + xr) / 3.0
        xl, gl = xc, gc
    if not area > 0.0:
        return np.nan
    return moment / area


@njit
def _bisector(x, mu, m):  # pragma: no cover - numba
    """defuzz_bisector of the piecewise-linear set (x[:m], mu[:m])."""
    total = 0.0
    for i in range(m - 1):
        total += 0.5 * (x[i + 1] - x[i]) * (mu[i] + mu[i + 1])
    if total <= 0.0:
        return np.nan
    half = 0.5 * total
    cum, prev, i = 0.0, 0.0, 0
    while i < m - 1:  # searchsorted(cumsum, half, "left"), clamped to the last piece
        prev = cum
        cum += 0.5 * (x[i + 1] - x[i]) * (mu[i] + mu[i + 1])
        if cum >= half or i == m - 2:
            break
        i += 1
    sub = half - (prev if i > 0 else 0.0)
    w = x[i + 1] - x[i]
    y1, y2 = mu[i], mu[i + 1]
    slope = (y2 - y1) / w
    root = math.sqrt(max(y1 * y1 + 2.0 * slope * sub, 0.0))
    return x[i] + 2.0 * sub / (y1 + root)


@njit
def _mom(x, mu, m):  # pragma: no cover - numba
    """defuzz_mom of (x[:m], mu[:m]): the length-weighted mean of the maximal plateaus, or
    the mean of the distinct maximal points when there is none."""
    top = 0.0
    for i in range(m):
        if mu[i] > top:
            top = mu[i]
    if top <= 0.0:
        return np.nan
    thr = top * (1.0 - 1e-9)  # samples interpolated onto a plateau edge may sit an ulp low
    length, dot = 0.0, 0.0
    for i in range(m - 1):
        if mu[i] >= thr and mu[i + 1] >= thr:
            L = x[i + 1] - x[i]
            length += L
            dot += L * (0.5 * (x[i] + x[i + 1]))
    if length > 0.0:
        return dot / length
    acc, count, seen = 0.0, 0, False
    last = 0.0
    for i in range(m):  # x is sorted: equal maximal points are neighbours among them
        if mu[i] >= thr and not (seen and x[i] == last):
            acc += x[i]
            count += 1
            seen, last = True, x[i]
    return acc / count


@njit
def infer(tab, s, x, out):  # pragma: no cover - numba
    """``out[j]`` = system j of ``tab`` at the inputs ``x[j]`` (x: (n, k)), clipped to the
    universes: :meth:`MamdaniSystem.evaluate` compiled (module doc); NaN where it raises."""
    mu, cut, g, M, y, par = s.mu, s.cut, s.g, tab.M, tab.y, tab.par
    for j in range(out.size):
        out[j] = np.nan
        nan_input = False
        for d in range(x.shape[1]):
            v = x[j, d]
            if v != v:
                nan_input = True
                break
            lo, hi = tab.lo[j, d], tab.hi[j, d]
            v = lo if v < lo else (hi if v > hi else v)
            for t in range(tab.n_terms[j, d]):
                mu[d, t] = _membership(
                    tab.gauss[j, d, t], par[j, d, t, 0], par[j, d, t, 1], par[j, d, t, 2],
                    par[j, d, t, 3], v,
                )  # fmt: skip
        if nan_input:
            continue
        K, N = tab.n_out[j], tab.n_y[j]
        _cuts(
            mu, cut, tab.rule_term, tab.rule_or, tab.rule_out, tab.n_rules[j], tab.and_prod[j],
            tab.or_probor[j], tab.acc_sum[j], j, K,
        )  # fmt: skip
        centroid = tab.defuzz[j] == 0
        # The aggregate max_q min(cut_q, M_q) (or cut_q M_q) on the grid, where it can be
        # non-zero: the firing terms' supports (and everywhere for bisector and mom).
        i0, i1 = N, -1
        for q in range(K):
            if cut[q] > 0.0:
                i0 = min(i0, tab.support[j, q, 0])
                i1 = max(i1, tab.support[j, q, 1])
        if i1 < 0:
            continue  # no rule fires: the rule base has a gap here
        if not centroid:
            i0, i1 = 0, N - 1
        for i in range(i0, i1 + 1):
            g[i] = 0.0
        scale = tab.imp_prod[j]
        for q in range(K):
            c = cut[q]
            if c > 0.0:
                for i in range(tab.support[j, q, 0], tab.support[j, q, 1] + 1):
                    m = M[j, q, i]
                    v = m * c if scale else (m if m < c else c)
                    if v > g[i]:
                        g[i] = v
        cells, xs, gs = s.pt_cell, s.pt_x, s.pt_g
        npt = 0 if scale else _cut_points(M, y, tab.mmax, tab.peak, cut, cells, xs, gs, j, K, N)
        if centroid:
            out[j] = _centroid(y, g, tab.w_area, tab.w_moment, cells, xs, gs, npt, j, i0, i1)
            continue
        ax, ag = s.ax, s.ag
        m, p = 0, 0
        for i in range(N):  # the grid with the points inserted after their cell's left node
            ax[m], ag[m] = y[j, i], g[i]
            m += 1
            while p < npt and cells[p] == i:
                ax[m], ag[m] = xs[p], gs[p]
                m += 1
                p += 1
        out[j] = _bisector(ax, ag, m) if tab.defuzz[j] == 1 else _mom(ax, ag, m)
