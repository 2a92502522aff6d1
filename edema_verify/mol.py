"""Time integration shared by the method-of-lines backends (fd and fem dynamics).

Both discretise Appendix A as  (1/M)(Mm ṗ + ċ w) = A p + f (+ f_q(t)),
c = −wᵀp/V (u eliminated exactly, u(1) = 0), with sparse Mm, A and
w = Mm 1 (fd: Mm = diag(V_i); fem: the r²-weighted Galerkin mass matrix).
:func:`neumann_form` and :func:`dirichlet_form` turn it into a linear system

    𝓜 ẏ = K y + b + s(t),

with y = (p, c), a constant, regular, sparse 𝓜 and a sparse K: the rank-one
coupling through c(t) is carried by c as one extra unknown (its row is a
differentiated linear constraint) instead of being eliminated into a dense
Jacobian. :func:`integrate` integrates it by
scipy's BDF (variable order and step, error control, dense output) with the
mass matrix handled exactly (:func:`mass_bdf`), in deviation variables
d = y − y∞ (K y∞ + b = 0), 𝓜 ḋ = K d + s(t): the rounding noise of K d then
shrinks with d, where that of K y + b would stay at eps·‖K‖·|y| and stall
BDF's Newton test at tight tolerances. :class:`MassBDF` relies on three
attributes of scipy's BDF (``I``, ``lu``, ``solve_lu``); it checks them and
fails loudly if a scipy release changes them, and a test compares it with BDF
on the dense ODE ẏ = 𝓜⁻¹K y.
"""
from __future__ import annotations

import copy
import functools
from dataclasses import dataclass
from typing import Callable

import numpy as np
import scipy.sparse as sp

from .errors import ConvergenceError, Unsupported

__all__ = ["MassForm", "neumann_form", "dirichlet_form", "onto_constraint", "integrate", "prepare", "banded_lu", "mass_bdf",
           "Trajectory", "check_forcing", "GAUSS3"]

#: a step with h < COLLAPSE·t, COLLAPSE_STEPS times in a row, ends the integration (loudly)
COLLAPSE, COLLAPSE_STEPS = 1e-8, 50

#: 3-point Gauss–Legendre on [0, 1] (cell integrals of manufactured sources)
GAUSS3 = ((1 - np.sqrt(3 / 5)) / 2, 0.5, (1 + np.sqrt(3 / 5)) / 2), (5 / 18, 8 / 18, 5 / 18)


def check_forcing(scene, backend):
    """The exact elimination of u needs no body force and homogeneous outer data."""
    fo = scene.forcing
    if fo is None:
        return
    if fo.momentum is not None or fo.u_outer != 0.0 or fo.p_outer != 0.0:
        raise Unsupported(f"backend {backend!r}: dynamic scenes accept only a mass forcing (with mass_rate) "
                          "and homogeneous outer data; the exact elimination of u needs no body force")
    if fo.mass is not None and fo.mass_rate is None:
        raise Unsupported(f"backend {backend!r}: a dynamic mass forcing needs its time derivative (mass_rate)")


def onto_constraint(A, f, p, extra=0.0):
    """p shifted by a constant onto the hidden constraint 1ᵀ(A p + f) + extra = 0
    (p = 0: the uniform start of u = 0, e = 0)."""
    one = np.ones(f.size)
    return p - (one @ (A @ p) + one @ f + extra) / (one @ (A @ one))


@dataclass
class MassForm:
    """𝓜 ẏ = K y + b + s(t) in y = (p, c) (b = (f, 0) enters only through y∞);
    ``state(p)`` is y with c = −wᵀp/V, and ``source(fq, fq_rate)`` maps a mass source
    (its load vector, and a callable giving that of ∂t q) to s. ``apply(p)``, if given,
    is A p evaluated without the assembled matrix's cancellation (differences first):
    the right-hand side then carries rounding eps·|p′| instead of eps·|p|/h² per row,
    which at fine grids is what keeps BDF's error test above the noise."""
    mass: sp.csc_matrix
    K: sp.csc_matrix
    state: Callable
    source: Callable
    apply: Callable | None = None


def neumann_form(Mm, A, f, w, M, apply=None) -> MassForm:
    """Γ̄ < ∞ (and the fd cell scheme at any Γ̄): the constants span the null space of
    Mm − w wᵀ/V, so the DAE has index 1 with the hidden constraint 1ᵀ(A p + f + f_q) = 0
    (everything that enters leaves through r = 1). With y = (p, c),

        (1/M)(Mm ṗ + ċ w) = A p + f + f_q,   1ᵀA ṗ = −1ᵀ ḟ_q,

    the second row being the time derivative of the hidden constraint, a linear
    invariant that BDF keeps to rounding (the start lies on it). Summing the first
    rows then gives d/dt (c + wᵀp/V) = 0 (Mm 1 = w): c's definition is kept too.
    𝓜 is regular (its Schur complement is −1ᵀA 1 > 0); it is sparse, bordered
    by the column w and the row 1ᵀA: O(n) nonzeros."""
    A = sp.csc_matrix(A)
    rA = A.T @ np.ones(f.size)
    return _bordered(Mm, A, w, M, float(w.sum()), sp.csr_matrix(rA[None, :]), sp.csr_matrix((1, 1)),
                     lambda fq, fq_rate: np.concatenate([fq, [-float(np.sum(fq_rate()))]]), apply)


def dirichlet_form(Mm, A, f, w, M, V, apply=None) -> MassForm:
    """Γ̄ = ∞ with p(1) = 0 imposed (fem): the free block of Mm − w wᵀ/V is regular
    (1 is not in the test space), the system is an ODE in y = (p, c),

        (1/M)(Mm ṗ + ċ w) = A p + f + f_q,   ċ + wᵀṗ/V = 0,

    the second row being c = −wᵀp/V differentiated (linear, kept to rounding)."""
    return _bordered(Mm, A, w, M, V, sp.csr_matrix(w[None, :] / V), sp.csr_matrix([[1.0]]),
                     lambda fq, fq_rate: np.concatenate([fq, [0.0]]), apply)


def _bordered(Mm, A, w, M, V, row, corner, source, apply=None) -> MassForm:
    """𝓜 = [[Mm/M, w/M], [row, corner]], K = [[A, 0], [0, 0]], y = (p, c), c = −wᵀp/V."""
    mass = sp.bmat([[sp.csc_matrix(Mm) / M, sp.csc_matrix(w[:, None] / M)], [row, corner]], format="csc")
    K = sp.bmat([[sp.csc_matrix(A), None], [None, sp.csc_matrix((1, 1))]], format="csc")

    def state(p):
        return np.concatenate([p, [-float(w @ p) / V]])

    return MassForm(mass, K, state, source, apply)


@functools.lru_cache(maxsize=None)
def mass_bdf():
    """The :class:`MassBDF` solver class (scipy imported on first use)."""
    from scipy.integrate import BDF

    class MassBDF(BDF):
        """scipy's BDF for 𝓜 ẏ = F(t, y) with a constant regular sparse 𝓜 and a constant
        sparse ``jac`` = ∂F/∂y = K; ``fun`` returns ẏ = 𝓜⁻¹F. scipy's Newton iteration solves
        (I − cJ) Δ = r with J = ∂ẏ/∂y = 𝓜⁻¹K; here the factorised matrix is the sparse
        pencil 𝓜 − cK and r is mapped to 𝓜 r, which is the same Newton step."""

        def __init__(self, fun, t0, y0, t_bound, *, mass, **options):
            super().__init__(fun, t0, y0, t_bound, **options)
            if not (sp.issparse(self.J) and sp.issparse(getattr(self, "I", None))
                    and callable(getattr(self, "solve_lu", None))):
                raise RuntimeError("MassBDF: scipy's BDF no longer exposes its sparse Newton matrix "
                                   "(I, J, solve_lu); the mass-matrix form needs updating")
            mass = sp.csc_matrix(mass)
            self.I = mass
            self.solve_lu = lambda LU, b: LU.solve(mass @ b)
            self.lu = self._factor

        def _factor(self, A):
            self.nlu += 1
            return banded_lu(A)

        def _step_impl(self):
            ok, message = super()._step_impl()
            if ok and self.h_abs < COLLAPSE * abs(self.t):
                self._small = getattr(self, "_small", 0) + 1
                if self._small >= COLLAPSE_STEPS:
                    return False, (f"the step size collapsed (h/t < {COLLAPSE:g} for {COLLAPSE_STEPS} steps "
                                   f"at t = {self.t:.3g}): rtol is below the rounding floor of this grid; "
                                   "loosen rtol or use fewer cells")
            else:
                self._small = 0
            return ok, message

    return MassBDF


class _Trace:
    """BDF's dense output of every step projected onto a few linear functionals of the state
    (rows ``L``): O(steps × functionals) memory, exact to the same interpolant."""

    def __init__(self, rows):
        self.rows = rows                      # (k, m) in the integrator's (permuted, deviation) variables
        self.t_old, self.t_new, self.h, self.order, self.D = [], [], [], [], []

    def add(self, solver):
        o = solver.order
        self.t_old.append(solver.t_old)
        self.t_new.append(solver.t)
        self.h.append(solver.h_abs * solver.direction)
        self.order.append(o)
        self.D.append(solver.D[:o + 1] @ self.rows.T)            # (order + 1, k)

    def __call__(self, t):
        """(k, len(t)) functionals at times t (deviation part)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((self.rows.shape[0], t.size))
        ends = np.asarray(self.t_new)
        idx = np.clip(np.searchsorted(ends, t, side="left"), 0, len(ends) - 1)
        for j, (tj, i) in enumerate(zip(t, idx)):
            o, h = self.order[i], self.h[i]
            x = (tj - (self.t_new[i] - h * np.arange(o))) / (h * (1 + np.arange(o)))
            out[:, j] = self.D[i][0] + self.D[i][1:].T @ np.cumprod(x)
        return out


class Trajectory:
    """The integrated solution in O(unknowns) memory: the step times ``t``, the ``trace``
    of a few linear functionals at every step (dense, any t), the full state at the
    ``kept`` times, and up to :data:`CHECKPOINTS` solver snapshots from which ``states(t)``
    re-integrates, bit for bit, to any other t (the same steps, factors and arithmetic).
    ``monitor`` holds the per-step values of an optional callable (e.g. the constraint)."""

    def __init__(self, solver_cls, args, kwargs, y_inf, perm, rows, keep, monitor, name):
        self._cls, self._args, self._kwargs = solver_cls, args, kwargs
        self._y_inf, self._perm, self._inv = y_inf, perm, np.argsort(perm)
        self.p_inf = y_inf[:-1]
        self.name = name
        self._trace = _Trace(np.zeros((0, y_inf.size)) if rows is None else
                             np.asarray(rows, dtype=float)[:, perm])
        self._trace_offset = None if rows is None else np.asarray(rows, dtype=float) @ y_inf
        self.keep = np.unique(np.asarray(keep, dtype=float)) if keep is not None else np.zeros(0)
        self.kept = {}
        self.checkpoints = []
        self._stride = 1
        self.monitor = []
        self._watch = monitor
        self.nfev = self.njev = self.nlu = 0
        self.message = ""

    # ---- the one pass ------------------------------------------------------------
    def run(self):
        solver = self._cls(*self._args, **self._kwargs)
        ts = [solver.t]
        self._snapshot(solver, 0)
        self._keep_between(solver, None, ts[0])
        if self._watch is not None:
            self.monitor.append(self._watch(solver.t, self._full(solver.y)[:-1]))
        steps = 0
        while solver.status == "running":
            message = solver.step()
            if solver.status == "failed":
                raise ConvergenceError(f"{self.name}: BDF failed: {message}")
            steps += 1
            ts.append(solver.t)
            self._trace.add(solver)
            self._keep_between(solver, solver.t_old, solver.t)
            if self._watch is not None:
                self.monitor.append(self._watch(solver.t, self._full(solver.y)[:-1]))
            if steps % self._stride == 0:
                self._snapshot(solver, steps)
        self.t = np.asarray(ts)
        self.nfev, self.njev, self.nlu = int(solver.nfev), int(solver.njev), int(solver.nlu)
        self.message = "The solver successfully reached the end of the integration interval."
        return self

    def _snapshot(self, solver, steps):
        if len(self.checkpoints) >= CHECKPOINTS:
            self.checkpoints = self.checkpoints[::2]      # thin out: every other one, double the stride
            self._stride *= 2
        if steps % self._stride == 0:
            snap = copy.copy(solver)
            snap.D = solver.D.copy()
            self.checkpoints.append((solver.t, snap))

    def _full(self, z):
        return z[self._inv] + self._y_inf

    def _keep_between(self, solver, t_old, t_new):
        k = self.keep
        sel = (k == t_new) if t_old is None else (k > t_old) & (k <= t_new)
        if not np.any(sel):
            return
        if t_old is None:
            self.kept[float(t_new)] = self._full(solver.y)
            return
        dense = solver.dense_output()
        for tk in k[sel]:
            self.kept[float(tk)] = self._full(dense(tk))

    # ---- answers -----------------------------------------------------------------
    def trace(self, t):
        """The functionals (rows given to :func:`integrate`) at times t, shape (k, len(t))."""
        return self._trace(t) + self._trace_offset[:, None]

    def states(self, t):
        """The full states y = (p, c) at times t, shape (m, len(t)): kept times directly,
        any other by re-integration from the last checkpoint before it."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        out = np.empty((self._y_inf.size, t.size))
        todo = []
        for j, tj in enumerate(t):
            if float(tj) in self.kept:
                out[:, j] = self.kept[float(tj)]
            else:
                todo.append(j)
        if todo:
            if t[todo].max() > self.t[-1] or t[todo].min() < self.t[0]:
                raise ValueError(f"{self.name}: times outside the integrated interval [{self.t[0]:g}, {self.t[-1]:g}]")
            cps = np.array([c[0] for c in self.checkpoints])
            solver = dense = None
            for j in sorted(todo, key=lambda j: t[j]):
                tj = t[j]
                i = max(int(np.searchsorted(cps, tj, side="left")) - 1, 0)
                if solver is None or cps[i] > solver.t:          # (re)start from the last checkpoint before tj
                    snap = self.checkpoints[i][1]
                    solver, dense = copy.copy(snap), None
                    solver.D = snap.D.copy()
                    if tj == solver.t:
                        out[:, j] = self._full(solver.y)
                        continue
                while solver.t < tj:
                    solver.step()
                    dense = None
                    if solver.status == "failed":                 # pragma: no cover - the same steps succeeded once
                        raise ConvergenceError(f"{self.name}: re-integration failed")
                if dense is None:
                    dense = solver.dense_output()
                out[:, j] = self._full(dense(tj))
        return out

    def sol(self, t):
        """p at t: shape (n_p,) for a scalar t, (n_p, len(t)) otherwise."""
        Y = self.states(t)[:-1]
        return Y if np.ndim(t) else Y[:, 0]


#: solver snapshots kept for re-integration (each O(unknowns))
CHECKPOINTS = 16


def prepare(form: MassForm):
    """(perm, 𝓜, K, row scale) as integrated: the unknowns z = y[perm] in reverse
    Cuthill–McKee order of the interior block with c last, so that the Newton matrix
    𝓜 − hK is banded plus one row and one column and its LU (no column reordering)
    has O(n) fill; rows scaled by 1/max|𝓜 row| (fd cell rows scale like V_i ∝ r²h
    over many decades, and unscaled, the LU's rounding in the small rows exceeded
    BDF's Newton test at tight rtol)."""
    from scipy.sparse.csgraph import reverse_cuthill_mckee
    m = form.mass.shape[0]
    inner = (abs(form.mass) + abs(form.K)).tocsr()[: m - 1, : m - 1]
    perm = np.append(np.asarray(reverse_cuthill_mckee(inner, symmetric_mode=True)), m - 1)
    mass = form.mass.tocsr()[perm][:, perm]
    K = form.K.tocsr()[perm][:, perm]
    rs = 1.0 / np.asarray(abs(mass).max(axis=1).todense()).ravel()
    return perm, (sp.diags(rs) @ mass).tocsc(), (sp.diags(rs) @ K).tocsc(), rs


def banded_lu(A):
    """SuperLU of a matrix from :func:`prepare`: no column reordering (the unknowns come
    banded, c last) and threshold pivoting (0.1), so that the border row is not pivoted
    into the band: O(n) fill."""
    from scipy.sparse.linalg import splu
    return splu(sp.csc_matrix(A), permc_spec="NATURAL", diag_pivot_thresh=0.1)


def integrate(form: MassForm, p0, p_inf, t_end, rtol, atol, source=None, name="method of lines",
              rows=None, keep=None, monitor=None) -> Trajectory:
    """Integrate 𝓜 ẏ = K y + b (+ s(t) = ``source(t)``) from y = state(p0) on [0, t_end]
    (p_inf: the steady pressure unknowns, A p∞ + f = 0); raises ConvergenceError on failure.
    ``rows`` (k, m): linear functionals of y traced densely at every step; ``keep``: times
    whose full state is stored; ``monitor(t, p)``: evaluated on every accepted step.
    Memory is O(unknowns) whatever the number of steps (:class:`Trajectory`)."""
    for what, M in (("mass matrix", form.mass), ("stiffness", form.K)):
        if not np.all(np.isfinite(M.data)):
            raise ConvergenceError(f"{name}: the {what} has non-finite entries (parameters overflow)")
    y_inf = form.state(np.asarray(p_inf, dtype=float))
    if not np.all(np.isfinite(y_inf)):
        raise ConvergenceError(f"{name}: the steady state is not finite")
    try:
        perm, mass, K, rs = prepare(form)
        lu = banded_lu(mass)
    except (RuntimeError, ZeroDivisionError, FloatingPointError) as exc:
        raise ConvergenceError(f"{name}: the mass matrix cannot be factorised ({exc})") from None
    if form.apply is None:
        Kz = K.__matmul__
    else:
        inv = np.argsort(perm)

        def Kz(z):
            y = z[inv]
            return rs * np.append(form.apply(y[:-1]), 0.0)[perm]
    if source is None:
        rhs = lambda t, z: lu.solve(Kz(z))
    else:
        rhs = lambda t, z: lu.solve(Kz(z) + rs * source(t)[perm])
    z0 = (form.state(np.asarray(p0, dtype=float)) - y_inf)[perm]
    traj = Trajectory(mass_bdf(), (rhs, 0.0, z0, float(t_end)),
                      dict(mass=mass, jac=K, rtol=rtol, atol=atol), y_inf, perm, rows, keep, monitor, name)
    try:
        return traj.run()
    except (RuntimeError, np.linalg.LinAlgError, ValueError) as exc:
        raise ConvergenceError(f"{name}: BDF failed ({type(exc).__name__}: {exc})") from None
