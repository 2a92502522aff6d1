"""Method of lines for the dynamic small-strain problem (Appendix A) — fem in space.

As in the fd method of lines, the momentum balance (A.10) is integrated exactly
in space, M e − p = c(t), and u(1) = 0 (∫ e dV = 0) gives c = −∫ r² p dr / V,
V = 1/3: u is eliminated exactly, u(r) = r⁻² ∫₀^r s² e ds. The mass balance
(A.11) is discretised by Galerkin in P1 or P2 Lagrange p (Lp jumps are nodes):

    (1/M)(Mm ṗ + ċ w) = A p + f,   ċ = −wᵀṗ/V,
    Mm = ∫ r² φ_i φ_j,  w = ∫ r² φ_i,  A = −∫ r² (φ_i′ φ_j′ + Lp φ_i φ_j) − Γ φ_i(1) φ_j(1),
    f = Y ∫ r² Lp φ_i.

The matrix E = Mm − w wᵀ/V is singular with the constants as null space
(Mm 1 = w), so for Γ < ∞ this is an index-1 DAE whose hidden constraint is
1ᵀ(A p + f) = 0 (everything that enters leaves through r = 1); it is written
as the sparse bordered system of :func:`edema_verify.mol.neumann_form`
(p = q + α 1, c = −α), which keeps the (linear) constraint invariant; the
consistent start is the uniform p₀ = Y ∫ r² Lp / (∫ r² Lp + Γ)
(u = 0 ⇒ e = 0 ⇒ p uniform).
For Γ = ∞, p(1) = 0 is a Dirichlet condition; the test functions vanish at
r = 1, the free block E_ff is regular, and the system is an ODE in (p, c)
(:func:`edema_verify.mol.dirichlet_form`) that starts exactly from the paper's
zero state: the discrete fast mode (rate ∝ 1/h) carries the initial layer that
the continuous DAE resolves by a jump. Both are linear with constant sparse
matrices (banded blocks bordered by one row and one column); scipy's BDF
integrates them with the mass matrix handled exactly, in deviation variables
(:mod:`edema_verify.mol`), so a step costs O(n).
"""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse.linalg as spla

from edema_verify.grids import layer_grid
from edema_verify.mol import check_forcing, dirichlet_form, integrate, neumann_form, onto_constraint
from edema_verify.solution import DynamicSolution

from .fem_common import at, element_of, element_values

__all__ = ["FEMMOLSystem", "solve_dynamic"]

_GX, _GW = np.polynomial.legendre.leggauss(4)       # exact for s² × P2


class FEMMOLSystem:
    """The Galerkin (P1/P2) semi-discrete dynamic system on mesh vertices ``nodes`` (module
    docstring): constant mass, stiffness and load, the bordered form, start, steady state."""

    def __init__(self, scene, nodes, degree):
        from skfem import Basis, BilinearForm, ElementLineP1, ElementLineP2, FacetBasis, LinearForm, MeshLine, asm
        s = self.scene = scene
        self.degree = degree
        self.verts = np.asarray(nodes, dtype=float)
        mesh = MeshLine(self.verts).with_boundaries({"outer": lambda x: at(x[0], 1.0)})
        el = ElementLineP2() if degree == 2 else ElementLineP1()
        ib = Basis(mesh, el, intorder=2 * degree + 3)
        self.edofs = ib.element_dofs
        self.ndofs = ib.N
        locs = self._locs = ib.doflocs[0]
        self.order = np.argsort(locs)
        self.r = locs[self.order]                      # the nodes, for output at "its nodes"
        lp = lambda x: s.lp_at(x)
        Mm = asm(BilinearForm(lambda u, v, w: w.x[0] ** 2 * u * v), ib).tocsc()
        K = asm(BilinearForm(lambda u, v, w: w.x[0] ** 2 * u.grad[0] * v.grad[0]), ib)
        Lm = asm(BilinearForm(lambda u, v, w: w.x[0] ** 2 * lp(w.x[0]) * u * v), ib)
        self.w = asm(LinearForm(lambda v, w: w.x[0] ** 2 * v), ib)
        f = s.Y * asm(LinearForm(lambda v, w: w.x[0] ** 2 * lp(w.x[0]) * v), ib)
        G = s.gamma
        if 0.0 < G < math.inf:
            fb = FacetBasis(mesh, el, facets="outer")
            Lm = Lm + G * asm(BilinearForm(lambda u, v, w: u * v), fb)
        self._reaction = Lm.tocsr()
        A = (-(K + Lm)).tocsc()
        X = np.asarray(ib.global_coordinates()[0])           # (nel, nq)
        self._dphi = np.stack([np.asarray(ib.basis[i][0].grad[0]) for i in range(self.edofs.shape[0])])
        self._r2dx = ib.dx * X ** 2
        fo = s.forcing
        self.sourced = fo is not None and fo.mass is not None
        if self.sourced:                               # manufactured source: quadrature → load vector
            import scipy.sparse as sp
            wdx = ib.dx * X ** 2
            rows, vals = [], []
            for i in range(self.edofs.shape[0]):
                rows.append(np.repeat(self.edofs[i], X.shape[1]))
                vals.append((np.asarray(ib.basis[i][0]) * wdx).ravel())
            cols = np.tile(np.arange(X.size), self.edofs.shape[0])
            self._Bq = sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), cols)), shape=(ib.N, X.size))
            self._qx, self._qlp = X.ravel(), s.lp_at(X.ravel())
        self.V = 1.0 / 3.0
        self.M = s.M
        self.A, self.capillary = A, f                 # capillary source Y ∫ r² Lp φ_i
        n = self.ndofs
        if math.isinf(G):
            last = int(np.argmin(np.abs(locs - 1.0)))
            self.free = np.setdiff1d(np.arange(n), [last])
        else:
            self.free = np.arange(n)
        fr = self.free
        if math.isinf(G):
            self.form = dirichlet_form(Mm[fr][:, fr], A[fr][:, fr], f[fr], self.w[fr], self.M, self.V, self.apply)
            self.gradC = None
        else:
            self.form = neumann_form(Mm, A, f, self.w, self.M, self.apply)
            self.gradC = np.asarray(A.sum(axis=0)).ravel()    # ∇ of the constraint 1ᵀ(A p + f)

    def apply(self, p):
        """A p on the free unknowns with the stiffness in difference form: per element
        p′ = Σ_j φ_j′ (p_j − p_0) (Σ_j φ_j′ = 0), then ∫ r² p′ φ_i′ scattered to the dofs."""
        full = np.zeros(self.ndofs)
        full[self.free] = p
        e = self.edofs
        diffs = full[e[1:]] - full[e[0]]                                  # (nloc − 1, nel)
        grad = np.einsum("jeq,je->eq", self._dphi[1:], diffs)
        local = np.einsum("ieq,eq->ie", self._dphi, grad * self._r2dx)
        stiff = np.bincount(e.ravel(), local.ravel(), minlength=self.ndofs)
        return -(stiff + self._reaction @ full)[self.free]

    def load(self, t, rate=False):
        """∫ r² q φ_i dr (``rate``: of ∂t q)."""
        fo = self.scene.terms
        return self._Bq @ (fo.q_rate if rate else fo.q)(self._qx, self._qlp, t)

    def source(self, t):
        """s(t) of the bordered system (Γ < ∞: keeping 1ᵀ(A p + f + f_q) = 0)."""
        return self.form.source(self.load(t)[self.free], lambda: self.load(t, rate=True))

    def full(self, P):
        """States (nt, n_free) → all nodal values (nt, ndofs) (p(1) = 0 when Γ = ∞)."""
        out = np.zeros((P.shape[0], self.ndofs))
        out[:, self.free] = P
        return out

    def consistent_start(self):
        """Zero (Γ = ∞) or the uniform p₀ on the constraint; a prescribed p(r, 0) is
        interpolated and, for Γ < ∞, shifted onto 1ᵀ(A p + f + f_q) = 0."""
        fo = self.scene.forcing
        if fo is not None and fo.p_initial is not None:
            p = np.asarray(fo.p_initial(self._locs), dtype=float)
            if self.gradC is None:
                return p[self.free]
            return onto_constraint(self.A, self.capillary, p, self.load(0.0).sum() if self.sourced else 0.0)
        if self.gradC is None:
            return np.zeros(self.free.size)
        return onto_constraint(self.A, self.capillary, np.zeros(self.ndofs))

    def constraint(self, P, t=None):
        """1ᵀ(A p + f + f_q) per state (Γ < ∞): the hidden constraint, zero on the exact manifold."""
        Pf = self.full(np.atleast_2d(P))
        C = Pf @ self.gradC + self.capillary.sum()
        if t is not None and self.sourced:
            C = C + np.array([self.load(ti).sum() for ti in np.atleast_1d(t)])
        return C

    def centre_rows(self):
        """Rows giving (p(0, t), e(0, t)) from the state y = (p_free, c): the dof at r = 0,
        e = (p + c)/M."""
        k = int(np.flatnonzero(self.free == int(np.argmin(np.abs(self._locs))))[0])
        rows = np.zeros((2, self.free.size + 1))
        rows[0, k] = 1.0
        rows[1, k] = rows[1, -1] = 1.0 / self.M
        return rows

    def steady(self):
        """The discrete steady pressure (free unknowns)."""
        fr = self.free
        return spla.spsolve(self.A[fr][:, fr].tocsc(), -self.capillary[fr])

    def offset(self, Pf):
        """c(t) = M e − p = −wᵀp/V (u(1) = 0)."""
        return -(Pf @ self.w) / self.V

    def fields_at(self, P, R):
        """u, du, p, dp, e at R for states P (nt, n_free)."""
        Pf = self.full(P)
        R = np.asarray(R, dtype=float)
        p, dp = element_values(self.verts, self.edofs, self.degree, Pf, R)
        c = self.offset(Pf)[:, None]
        e = (p + c) / self.M
        # ∫₀^R s² p ds: whole elements before R plus the partial element (4-point Gauss, exact)
        v = self.verts
        nel = v.size - 1
        a, bnd = v[:-1], v[1:]
        sq = a[:, None] + (bnd - a)[:, None] * (_GX + 1) / 2              # (nel, 4)
        el = np.repeat(np.arange(nel), 4)
        pv, _ = element_values(v, self.edofs, self.degree, Pf, sq.ravel(), elem=el)
        whole = (pv.reshape(-1, nel, 4) * (sq ** 2 * (bnd - a)[:, None] / 2 * _GW)).sum(axis=2)
        cum = np.concatenate([np.zeros((Pf.shape[0], 1)), np.cumsum(whole, axis=1)], axis=1)
        eR = element_of(v, R)
        lo = v[eR]
        pts = lo[:, None] + (R - lo)[:, None] * (_GX + 1) / 2              # (nR, 4)
        pp, _ = element_values(v, self.edofs, self.degree, Pf, pts.ravel(), elem=np.repeat(eR, 4))
        part = (pp.reshape(-1, R.size, 4) * (pts ** 2 * (R - lo)[:, None] / 2 * _GW)).sum(axis=2)
        integral = cum[:, eR] + part + c * R ** 3 / 3.0
        Rs = np.where(R > 0, R, 1.0)
        u = np.where(R > 0, integral / (self.M * Rs ** 2), 0.0)
        du = np.where(R > 0, e - 2.0 * u / Rs, e / 3.0)
        return {"u": u, "du": du, "p": p, "dp": dp, "e": e}


def solve_dynamic(scene, n, degree=2, rtol=1e-8, atol=None, name="fem", times=None):
    """The Galerkin method-of-lines answer of a dynamic scene on about ``n`` elements of
    degree ``degree`` at BDF tolerance ``rtol`` (a verified DynamicSolution)."""
    check_forcing(scene, name)
    t0 = time.perf_counter()
    nodes = layer_grid(scene, n, graded=True)
    sysm = FEMMOLSystem(scene, nodes, degree)
    p0 = sysm.consistent_start()
    atol = 1e-3 * rtol * max(abs(scene.Y), 1e-300) if atol is None else atol
    t1 = time.perf_counter()
    watch = None if sysm.gradC is None else (lambda t, p: float(sysm.constraint(p[None, :], t)[0]))
    res = integrate(sysm.form, p0, sysm.steady(), scene.t_end, rtol, atol,
                    source=sysm.source if sysm.sourced else None, name=f"{name} (method of lines)",
                    rows=sysm.centre_rows(), keep=DynamicSolution.keep_times(scene, times), monitor=watch)
    t2 = time.perf_counter()
    if sysm.gradC is not None:
        drift = float(np.max(np.abs(res.monitor))) / max(float(np.abs(sysm.capillary).sum()), 1e-300)
        start = (f"consistent uniform p0 = {p0[0]:.6g} (u = 0)" if not scene.forced
                 else "prescribed p(r, 0), interpolated and shifted onto the constraint")
    else:
        drift = 0.0                                    # no algebraic constraint left in the ODE
        start = ("p0 = 0 (Γ = ∞: regular ODE, the fast mode carries the initial layer)" if not scene.forced
                 else "prescribed p(r, 0), interpolated")
    return DynamicSolution(scene=scene, backend=name, system=sysm, ode=res, steady=res.p_inf,
                           resolution={"elements": int(nodes.size - 1), "degree": degree, "n": n,
                                       "rtol": rtol, "atol": atol, "unknowns": int(p0.size)},
                           setup_time=t1 - t0, solve_time=t2 - t1,
                           diagnostics={"nfev": int(res.nfev), "njev": int(res.njev), "nlu": int(res.nlu),
                                        "steps": int(res.t.size - 1), "checkpoints": len(res.checkpoints), "constraint_drift": drift,
                                        "initial_values": start,
                                        "integrator": "scipy BDF, sparse bordered mass-matrix form"})
