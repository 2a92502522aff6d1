"""Method of lines for the dynamic small-strain problem (Appendix A) — fd in space.

Cell-centred p_i on cells [r_i, r_{i+1}] (every interface a face), u on faces.
The momentum balance (A.10) integrates exactly in space: M e − p = c(t), with
e_i = (r_{i+1}² u_{i+1} − r_i² u_i)/V_i the cell dilation and V_i = ∫ r² dr.
u(1) = 0 gives Σ V_i e_i = 0, so c = −Σ V_i p_i / Σ V_i: u is eliminated
exactly. The mass balance (A.11) per cell,

    (V_i/M)(ṗ_i + ċ) = F_{i+1} − F_i + V_i Lp_i (Y − p_i) =: g_i(p),

F_j = r_j² (p_j − p_{j−1})/(r̃_j − r̃_{j−1}), F_0 = 0, F_N = −β p_{N−1} with
β = Γ/(1 + Γ (1 − r̃_{N−1})) (Γ = ∞: 1/(1 − r̃_{N−1})), is a DAE of index 1: its
mass matrix has the constants as null space and Σ g_i = 0 (all the fluid that
enters leaves through r = 1) is the hidden algebraic constraint. It is written
as the sparse bordered system of :func:`edema_verify.mol.neumann_form`
(unknowns p and c, Mm = diag(V_i), A tridiagonal) and integrated by scipy's BDF with
that mass matrix (error-controlled, variable order; the Newton matrix is
tridiagonal bordered by one row and one column, O(N) to factorise). The
discrete system is affine, so the constraint is kept to rounding (Σ g is a
linear invariant).

Consistent initial values: u(r, 0) = 0 forces e = 0, hence a uniform p(0) = p₀
with Σ g(p₀ 1) = 0. The zero pressure of the paper's initial condition cannot
hold; p₀ → 0 as the grid is refined (Γ = ∞), and p relaxes to the boundary
value in an initial layer at r = 1 of width O(√t). e(0, t) is unaffected at
leading order (e = Lp Y t at early times).
"""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from edema_verify.grids import layer_grid
from edema_verify.mol import GAUSS3, check_forcing, integrate, neumann_form, onto_constraint
from edema_verify.newton import complex_step_jacobian
from edema_verify.solution import DynamicSolution

__all__ = ["solve_dynamic"]


class MOLSystem:
    """The fd semi-discrete dynamic system on cell faces ``faces`` (module docstring): the
    bordered mass-matrix form, the consistent start, the steady state and field evaluation."""

    def __init__(self, scene, faces):
        s = self.scene = scene
        r = self.r = np.asarray(faces, dtype=float)
        self.N = N = r.size - 1
        self.V = (r[1:] ** 3 - r[:-1] ** 3) / 3.0
        self.rc = 0.5 * (r[1:] + r[:-1])
        self.Lp = s.lp_at(self.rc)
        G = s.gamma
        hb = 1.0 - self.rc[-1]
        self.beta = 1.0 / hb if math.isinf(G) else G / (1.0 + G * hb)
        self.coef = r[1:-1] ** 2 / np.diff(self.rc)
        self.M = s.M
        fo = s.forcing
        self.sourced = fo is not None and fo.mass is not None
        if self.sourced:                                       # manufactured source: cell integrals
            x, wq = (np.array(v) for v in GAUSS3)
            h = np.diff(r)[:, None]
            self._qr = r[:-1, None] + h * x
            self._qw = h * wq * self._qr ** 2
        self.capillary = self.V * self.Lp * s.Y
        tri = sp.diags([np.ones(N - 1), np.ones(N), np.ones(N - 1)], [-1, 0, 1])
        self.A = complex_step_jacobian(self.g, np.zeros(N), tri, [np.arange(k, N, 3) for k in range(3)])  # g = A p + f
        self.form = neumann_form(sp.diags(self.V), self.A, self.capillary, self.V, self.M)

    def g(self, p):
        """g(p) = A p + capillary source: the cells' net fluid gain (complex-step safe)."""
        F = np.zeros(self.N + 1, dtype=np.result_type(p, float))
        F[1:-1] = self.coef * np.diff(p)
        F[-1] = -self.beta * p[-1]
        return np.diff(F) + self.V * self.Lp * (self.scene.Y - p)

    def Q(self, t, rate=False):
        """∫ r² q dr per cell (``rate``: of ∂t q)."""
        fo = self.scene.terms
        fn = fo.q_rate if rate else fo.q
        return (fn(self._qr, self.Lp[:, None], t) * self._qw).sum(axis=1)

    def source(self, t):
        """s(t) of the bordered system (:func:`~edema_verify.mol.neumann_form`)."""
        return self.form.source(self.Q(t), lambda: self.Q(t, rate=True))

    def consistent_start(self):
        """Uniform p₀ with Σ g(p₀) = 0 (u = 0, so e = 0 and p is uniform); with a
        prescribed p(r, 0), its cell-centre values shifted onto Σ (g + Q) = 0."""
        fo = self.scene.forcing
        if fo is not None and fo.p_initial is not None:
            p = np.asarray(fo.p_initial(self.rc), dtype=float)
            return onto_constraint(self.A, self.capillary, p, self.Q(0.0).sum() if self.sourced else 0.0)
        return onto_constraint(self.A, self.capillary, np.zeros(self.N))

    def offset(self, p):
        """c(t) = M e − p, the same in every cell (u(1) = 0 fixes it: c = −Σ V_i p_i / Σ V_i)."""
        return -np.tensordot(self.V, p, axes=(0, 0)) / self.V.sum()

    def _knots(self, P):
        rc = self.rc
        b = (P[:, 1] - P[:, 0]) / (rc[1] ** 2 - rc[0] ** 2)
        p_centre = P[:, 0] - b * rc[0] ** 2
        G = self.scene.gamma
        pb = np.zeros(P.shape[0]) if math.isinf(G) else P[:, -1] / (1.0 + G * (1.0 - rc[-1]))
        return np.concatenate([[0.0], rc, [1.0]]), np.column_stack([p_centre, P, pb])

    def fields_at(self, P, R):
        """u, du, p, dp, e at R for cell states P (nt, N): p linear between cell centres
        (even in r at the centre, the boundary value at r = 1), u from the exact face values."""
        xk, pk = self._knots(P)
        p = np.array([np.interp(R, xk, row) for row in pk])
        dp = np.array([np.interp(R, 0.5 * (xk[1:] + xk[:-1]), np.diff(row) / np.diff(xk)) for row in pk])
        c = self.offset(P.T)[:, None]
        e_cells = (P + c) / self.M
        r = self.r
        flux = np.concatenate([np.zeros((P.shape[0], 1)), np.cumsum(self.V * e_cells, axis=1)], axis=1)
        safe = np.where(r > 0, r, 1.0)
        u_faces = np.where(r > 0, flux / safe ** 2, 0.0)
        u_faces[:, -1] = 0.0
        u = np.array([np.interp(R, r, row) for row in u_faces])
        e = (p + c) / self.M
        Rs = np.where(R > 0, R, 1.0)
        du = np.where(R > 0, e - 2.0 * u / Rs, e / 3.0)
        return {"u": u, "du": du, "p": p, "dp": dp, "e": e}

    def centre_rows(self):
        """Rows giving (p(0, t), e(0, t)) from the state y = (p, c): p extrapolated even in r
        from the first two cell centres (as :meth:`fields_at`), e = (p + c)/M."""
        rc = self.rc
        w = rc[0] ** 2 / (rc[1] ** 2 - rc[0] ** 2)
        rows = np.zeros((2, self.N + 1))
        rows[0, 0], rows[0, 1] = 1.0 + w, -w
        rows[1] = rows[0] / self.M
        rows[1, -1] = 1.0 / self.M
        return rows

    def steady(self):
        """The discrete steady state: g(p) = 0 (a tridiagonal solve)."""
        return spla.spsolve(self.A, -self.capillary)


def solve_dynamic(scene, n, rtol=1e-8, atol=None, times=None):
    """The fd method-of-lines answer of a dynamic scene on about ``n`` cells at BDF tolerance
    ``rtol`` (a verified DynamicSolution; ConvergenceError if BDF fails); the states at
    ``times`` (and the default output times) are kept, any other is re-integrated."""
    check_forcing(scene, "fd")
    t0 = time.perf_counter()
    faces = layer_grid(scene, n, graded=True)
    sysm = MOLSystem(scene, faces)
    p0 = sysm.consistent_start()
    atol = 1e-3 * rtol * max(abs(scene.Y), 1e-300) if atol is None else atol
    t1 = time.perf_counter()
    watch = lambda t, p: sysm.g(p).sum() + (sysm.Q(t).sum() if sysm.sourced else 0.0)
    res = integrate(sysm.form, p0, sysm.steady(), scene.t_end, rtol, atol,
                    source=sysm.source if sysm.sourced else None, name="fd (method of lines)",
                    rows=sysm.centre_rows(), keep=DynamicSolution.keep_times(scene, times), monitor=watch)
    t2 = time.perf_counter()
    drift = float(np.max(np.abs(res.monitor)))
    return DynamicSolution(scene=scene, backend="fd", system=sysm, ode=res, steady=res.p_inf,
                           resolution={"cells": sysm.N, "n": n, "rtol": rtol, "atol": atol},
                           setup_time=t1 - t0, solve_time=t2 - t1,
                           diagnostics={"nfev": int(res.nfev), "njev": int(res.njev), "nlu": int(res.nlu),
                                        "steps": int(res.t.size - 1), "checkpoints": len(res.checkpoints), "constraint_drift": drift,
                                        "initial_values": (f"consistent uniform p0 = {p0[0]:.6g} (u = 0)" if not scene.forced
                                                           else "prescribed p(r, 0), shifted onto the constraint"),
                                        "integrator": "scipy BDF, sparse bordered mass-matrix form"})
