"""Solution objects returned by every backend."""
from __future__ import annotations

from dataclasses import dataclass, field
import math
from typing import Callable, Optional

import numpy as np

from . import physics

__all__ = ["Solution", "DynamicSolution", "LayerSpline", "layer_index", "extrapolated"]


def layer_index(scene, R):
    """Layer of each point (an interface point goes to the layer on its left)."""
    return np.clip(np.searchsorted(np.array(scene.edges), np.asarray(R, dtype=float), side="left"),
                   0, scene.n_layers - 1)


class LayerSpline:
    """C² cubic spline of nodal values on each layer (no smoothing across an Lp jump,
    where p″ jumps); returns values and first derivatives. One spline per layer carries
    every field (values stacked), so each evaluation is one piecewise-polynomial call."""

    def __init__(self, scene, R, values: dict):
        from scipy.interpolate import CubicSpline
        self.scene = scene
        self.keys = list(values)
        V = np.stack([np.asarray(values[k], dtype=float) for k in self.keys], axis=-1)
        bounds = scene.bounds
        self.pieces = []
        for i in range(scene.n_layers):
            sel = (R >= bounds[i] - 1e-15) & (R <= bounds[i + 1] + 1e-15)
            Ri = R[sel]
            order = np.argsort(Ri)
            Ri, Vi = Ri[order], V[sel][order]
            if Ri.size >= 4:
                sp = CubicSpline(Ri, Vi)
                x, c = np.asarray(sp.x, dtype=float), sp.c
            else:                          # < 4 nodes: the interpolating polynomial, one interval
                x = np.array([Ri[0], Ri[-1] if Ri.size > 1 else Ri[0] + 1.0])
                c = np.polyfit(Ri - Ri[0], Vi, Ri.size - 1)[:, None, :] if Ri.size > 1 else Vi[None]
            c4 = np.zeros((4,) + c.shape[1:])
            c4[4 - c.shape[0]:] = c                             # degree < 3: leading zeros
            self.pieces.append((x, c4))

    def __call__(self, R):
        """Values and first derivatives of every field at R (Horner on the local cubics; each
        layer's first and last cubic extend beyond it, as scipy's PPoly does)."""
        R = np.asarray(R, dtype=float)
        flat = R.ravel()
        idx = layer_index(self.scene, flat) if len(self.pieces) > 1 else None
        nk = len(self.keys)
        val, der = np.empty((flat.size, nk)), np.empty((flat.size, nk))
        for i, (x, c) in enumerate(self.pieces):
            sel = slice(None) if idx is None else idx == i
            xs = flat[sel]
            if not xs.size:
                continue
            j = np.clip(np.searchsorted(x, xs, side="right") - 1, 0, x.size - 2)
            t = (xs - x[j])[:, None]
            c3, c2, c1, c0 = c[0, j], c[1, j], c[2, j], c[3, j]
            val[sel] = ((c3 * t + c2) * t + c1) * t + c0
            der[sel] = (3.0 * c3 * t + 2.0 * c2) * t + c1
        out = {}
        for j, k in enumerate(self.keys):
            out[k] = val[:, j].reshape(R.shape)
            out["d" + k] = der[:, j].reshape(R.shape)
        return out


@dataclass
class Solution:
    """A verified steady solution (only a converged solve ever returns one).

    Attributes
    ----------
    scene, backend : the problem solved and the backend's name.
    R, u, p : the backend's own nodes and nodal values (sorted in R).
    interpolant : callable R -> {"u", "du", "p", "dp"}, the backend's own continuous
        representation; :meth:`eval` calls it, :meth:`fields` adds every derived
        quantity through :mod:`edema_verify.physics`.
    iterations : nonlinear iterations (Newton steps, or solve_bvp's iterations).
    backward_error : the final residual measure (Newton's normwise backward error, or
        solve_bvp's largest RMS collocation residual).
    resolution : the resolution actually used (nodes, elements, levels, ...).
    setup_time, solve_time : seconds (``time.perf_counter``), their sum ``wall_time``.
    error_estimate : None for a fixed-resolution solve; after ``--tol`` one relative
        estimate per reported quantity (:mod:`edema_verify.quantities`), ``relative``
        their max, and ``method``.
    diagnostics : backend-specific counters and notes.

    >>> from edema_verify.api import solve
    >>> sol = solve("fig3", "spectral", tol=1e-8)
    >>> f = sol.fields([0.0, 0.2, 1.0])           # every derived field, through the physics core
    >>> sorted(f)[:4], round(float(f["J"][0]), 4), sol.error_estimate["relative"] <= 1e-8
    (['J', 'compressive_stress_r', 'compressive_stress_t', 'f'], 1.1553, True)
    >>> round(sol.periphery()["max_stretch_t"], 5), abs(sol.balance()["mismatch"]) < 1e-8
    (1.03765, True)
    """
    scene: object
    backend: str
    R: np.ndarray
    u: np.ndarray
    p: np.ndarray
    interpolant: Callable
    message: str = "converged"
    iterations: int = 0
    backward_error: float = float("nan")
    resolution: dict = field(default_factory=dict)
    setup_time: float = 0.0
    solve_time: float = 0.0
    error_estimate: Optional[dict] = None
    diagnostics: dict = field(default_factory=dict)

    success = True            #: a Solution exists only for a verified, converged solve
    converged = True

    @property
    def wall_time(self) -> float:
        """setup_time + solve_time [s]."""
        return self.setup_time + self.solve_time

    def eval(self, R) -> dict:
        """u, du, p, dp at R."""
        return self.interpolant(np.asarray(R, dtype=float))

    def fields(self, R) -> dict:
        """Every field of :func:`edema_verify.physics.derived` at R."""
        R = np.asarray(R, dtype=float)
        e = self.eval(R)
        s = self.scene
        u = e["u"]
        if np.any((R > 0) & (R < physics.CENTRE)):
            u = physics.centre_regular(R, u, e["du"], self.eval(np.array([0.0]))["du"][0])
        return physics.derived(R, u, e["du"], e["p"], s.lam, s.mu, s.kinematics)

    def outflow(self) -> float:
        """The Lagrangian outflow through R = 1, −m̂ p′(1). For Γ̄ ≤ 1 it is evaluated as
        ĉ Γ̄ (p(1) − p_outer), which the boundary condition makes equal to it, so that a small
        Γ̄ does not measure the rounding of a derivative (ĉ Γ̄ δp(1) ≤ δp(1)); for Γ̄ > 1
        from p′(1), as Γ̄ δp(1) would amplify the rounding of p(1) ≈ outflow/Γ̄."""
        s = self.scene
        e = self.eval(np.array([1.0]))
        er, et = physics.strains(np.array([1.0]), e["u"], e["du"])
        m, _, c = physics.fluid_coefficients(er, et, s.kinematics)
        if s.gamma > 1.0:
            return float(-(m[0] * e["dp"][0]))
        return float(c[0] * s.gamma * (e["p"][0] - s.terms.p_outer))

    def balance(self) -> dict:
        """Global fluid balance: the capillary inflow ∫ (Ĵ Lp (Y − p) + q) R² dR against the
        outflow at R = 1, −m̂ p′ (the Lagrangian flux; = ĉ Γ (p − p_outer) by the boundary
        condition). 4-point Gauss on every interval of the backend's own nodes, split at
        the layer interfaces; ``mismatch`` is relative to the largest possible inflow
        (floored at the normal range, so a subnormal Ȳ compares nothing)."""
        s = self.scene
        nodes = np.unique(np.concatenate([np.asarray(self.R, dtype=float), s.bounds]))
        x, w = np.polynomial.legendre.leggauss(4)
        a, b = nodes[:-1, None], nodes[1:, None]
        Rq = (a + (b - a) * (x + 1) / 2).ravel()
        wq = ((b - a) / 2 * w).ravel()
        e = self.eval(Rq)
        er, et = physics.strains(Rq, e["u"], e["du"])
        _, J, _ = physics.fluid_coefficients(er, et, s.kinematics)
        p = e["p"]
        Lp = s.lp_at(Rq)
        src = J * Lp * (s.Y - p) + (s.terms.q(Rq, Lp) if s.forced else 0.0)
        inflow = float(np.sum(wq * Rq ** 2 * src))
        scale = float(np.sum(wq * Rq ** 2 * np.abs(J * Lp * s.Y))) + abs(inflow)
        outflow = self.outflow()
        scale = max(scale, 1e3 * np.finfo(float).tiny)     # subnormal loads: nothing to compare
        return {"inflow": inflow, "outflow": outflow, "mismatch": abs(inflow - outflow) / scale}

    def periphery(self) -> dict:
        """Fig 4 maxima over the periphery R_damage < R ≤ 1 (whole domain without damage);
        computed once per answer (its interpolant never changes)."""
        if "_periphery" not in self.__dict__:
            lo = self.scene.edges[0] if self.scene.edges else 0.0
            self._periphery = physics.periphery_maxima(self.fields, lo, 1.0)
        return dict(self._periphery)


def extrapolated(fine: Solution, coarse: Solution, order: float, **changes) -> Solution:
    """Richardson extrapolation of two nested solutions of order ``order``:
    fine + (fine − coarse)/(2^order − 1), applied to u, u′, p, p′ at every point (every
    derived quantity then follows from the extrapolated primaries)."""
    c = 1.0 / (2.0 ** order - 1.0)

    def interp(R):
        a, b = fine.eval(R), coarse.eval(R)
        return {k: a[k] + c * (a[k] - b[k]) for k in a}
    e = interp(np.asarray(fine.R, dtype=float))
    kw = dict(scene=fine.scene, backend=fine.backend, R=fine.R, u=e["u"], p=e["p"], interpolant=interp,
              message=fine.message + "; Richardson-extrapolated", iterations=fine.iterations,
              backward_error=max(fine.backward_error, coarse.backward_error),
              resolution={**fine.resolution, "extrapolated_from": [coarse.resolution.get("n"), fine.resolution.get("n")]},
              diagnostics=dict(fine.diagnostics))
    kw.update(changes)
    return Solution(**kw)


@dataclass
class DynamicSolution:
    """A verified method-of-lines solution of a dynamic scene.

    ``system`` is the backend's semi-discrete system: it owns the state layout and
    provides ``r`` (its nodes), ``fields_at(P, R)`` (u, du, p, dp, e at R for
    states P of shape (nt, n_states)) and ``steady()``; ``ode`` is the integrator's
    :class:`~edema_verify.mol.Trajectory` (O(unknowns) memory: the centre traced at every
    step, states kept at the default and requested times, any other re-integrated). ``eval(R, t)`` and ``fields(R, t)`` return arrays
    of shape (len(t), len(R)). ``steps`` counts BDF steps, ``constraint_drift`` is the
    largest violation of the hidden constraint over the accepted steps."""
    scene: object
    backend: str
    system: object
    ode: object
    steady: np.ndarray
    resolution: dict = field(default_factory=dict)
    setup_time: float = 0.0
    solve_time: float = 0.0
    diagnostics: dict = field(default_factory=dict)
    message: str = "BDF converged"
    error_estimate: Optional[dict] = None

    success = True
    converged = True

    @property
    def steps(self) -> int:
        """BDF steps taken."""
        return self.diagnostics.get("steps", 0)

    @property
    def constraint_drift(self) -> float:
        """Largest violation of the hidden constraint over the steps (relative)."""
        return self.diagnostics.get("constraint_drift", float("nan"))

    @property
    def wall_time(self):
        """setup_time + solve_time [s]."""
        return self.setup_time + self.solve_time

    @property
    def R(self):
        """The semi-discrete system's nodes."""
        return self.system.r

    def default_times(self):
        """Output times when none are asked for: 0, t_end/10, …, t_end."""
        return np.linspace(0.0, self.scene.t_end, 11)

    @staticmethod
    def keep_times(scene, times=None):
        """The times whose states a method-of-lines solve stores: the default output times
        and ``times`` (any other t is re-integrated from a checkpoint)."""
        t = np.linspace(0.0, scene.t_end, 11)
        return t if times is None else np.union1d(t, np.asarray(times, dtype=float))

    def states(self, t):
        """The integrator's pressure unknowns at times t, shape (len(t), n_states)."""
        return np.atleast_2d(self.ode.sol(np.atleast_1d(np.asarray(t, dtype=float)))).T

    def eval(self, R, t) -> dict:
        """u, du, p, dp, e at (t, R), arrays of shape (len(t), len(R))."""
        R = np.atleast_1d(np.asarray(R, dtype=float))
        return self.system.fields_at(self.states(t), R)

    def fields(self, R, t) -> dict:
        """Every derived field at (t, R) (small strain)."""
        R = np.atleast_1d(np.asarray(R, dtype=float))
        ev = self.eval(R, t)
        s = self.scene
        return physics.derived(R[None, :], ev["u"], ev["du"], ev["p"], s.lam, s.mu, "small")

    def centre(self, t):
        """(p(0, t), e(0, t)), from the integrator's dense trace of the centre (any t, no
        re-integration)."""
        tr = self.ode.trace(np.atleast_1d(np.asarray(t, dtype=float)))
        return tr[0], tr[1]

    def t_ss(self):
        """First t with |p(0,t) − p∞(0)| = p∞(0)/e, by Brent's method on the dense output;
        None when p(0, t) has not reached that band by t_end."""
        if hasattr(self, "_t_ss"):
            return self._t_ss
        from scipy.optimize import brentq
        pinf = float(self.system.fields_at(self.steady[None, :], np.array([0.0]))["p"][0, 0])
        h = lambda t: abs(float(self.centre(t)[0][0]) - pinf) - pinf / math.e
        ts = self.ode.t
        vals = np.abs(self.centre(ts)[0] - pinf) - pinf / math.e      # one batched evaluation
        for a, b, va, vb in zip(ts, ts[1:], vals, vals[1:]):
            if va > 0 >= vb:
                self._t_ss = float(brentq(h, a, b, xtol=1e-14, rtol=1e-12))
                return self._t_ss
        self._t_ss = None
        return None
