"""Galerkin backend on scikit-fem: Lagrange P1 or P2 for both u and p, Newton.

Weak forms in the reference configuration (test functions v for momentum, q
for mass, the R² of the spherical volume element written out; strains
er = u′, et = u/R at the quadrature points, which are interior, so R > 0):

    R_u(v) = ∫ R² S_RR v′ + (2R S_ΘΘ + R² ĉ p′ − R² b) v dR
    R_p(q) = ∫ R² m̂ p′ q′ − R² (Ĵ Lp (Y − p) + q_m) q dR + ĉ Γ (p − p_outer) q |_{R=1}

u(0) = 0 and u(1) = u_outer are imposed by row replacement (p(1) = p_outer when
Γ = ∞); p′(0) = 0 and the regularity at R = 0 are natural, because every term
carries R² (or 2R) and vanishes there. Constitutive functions and their
derivatives come from :mod:`edema_verify.physics`, so the Jacobian is
consistent by construction (checked by a Taylor test). Every Lp jump is a mesh
node. Equal order is stable: p obeys its own elliptic mass balance (no
inf–sup pairing as in incompressible flow); P2 is the default (order 3 in L²).

Post-processing: u, p and their derivatives are evaluated element-wise from the
element polynomials (derivatives one order lower than the values).
"""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from edema_verify import physics
from edema_verify.grids import layer_grid
from edema_verify.solution import Solution

from .base import Backend
from edema_verify.newton import solve_nonlinear

__all__ = ["FEMBackend", "FEMSystem", "element_values", "element_of", "at"]


def at(x, v):
    """Exactly-placed end nodes (graded meshes put nodes within 1e-5 of R = 1, so
    np.isclose's default tolerance would pin several of them)."""
    return np.abs(np.asarray(x) - v) <= 1e-13


class FEMSystem:
    def __init__(self, scene, nodes, degree):
        from skfem import Basis, ElementLineP1, ElementLineP2, FacetBasis, MeshLine
        self.scene = scene
        self.degree = degree
        self.nodes = np.asarray(nodes, dtype=float)
        mesh = MeshLine(self.nodes).with_boundaries({"outer": lambda x: at(x[0], 1.0)})
        el = ElementLineP2() if degree == 2 else ElementLineP1()
        self.ib = Basis(mesh, el * el, intorder=2 * degree + 3)
        self.fb = FacetBasis(mesh, el * el, facets="outer")
        self.iu, self.ip = self.ib.split_indices()
        self.bu = Basis(mesh, el)
        locs = self.ib.doflocs[0]
        dof_u = self.iu[at(locs[self.iu], 0.0) | at(locs[self.iu], 1.0)]
        D = list(dof_u)
        self.xD = {int(d): (scene.f.u_outer if at(locs[d], 1.0) else 0.0) for d in dof_u}
        if math.isinf(scene.gamma):
            d = int(self.ip[at(locs[self.ip], 1.0)][0])
            D.append(d)
            self.xD[d] = scene.f.p_outer
        self.D = np.array(sorted(self.xD))
        self.N = self.ib.N
        self.Rq = self.ib.global_coordinates()[0]
        self._forms()

    def _forms(self):
        from skfem import BilinearForm, LinearForm
        s = self.scene
        kin, lam, mu, Y, G = s.kinematics, s.lam, s.mu, s.Y, s.gamma

        def state(w):
            R = w.x[0]
            u, du = w.uu, w.uu.grad[0]
            p, dp = w.pp, w.pp.grad[0]
            return R, u, du, p, dp, du, u / R

        @LinearForm
        def residual(v, q, w):
            R, u, du, p, dp, er, et = state(w)
            Srr, Stt = physics.stresses(er, et, lam, mu, kin)
            m, J, c = physics.fluid_coefficients(er, et, kin)
            Lp = s.lp_at(R)
            ru = R * R * Srr * v.grad[0] + (2 * R * Stt + R * R * c * dp) * v
            rp = R * R * m * dp * q.grad[0] - R * R * J * Lp * (Y - p) * q
            if s.forced:
                ru = ru - R * R * s.f.b(R) * v
                rp = rp - R * R * s.f.q(R, Lp) * q
            return ru + rp

        @BilinearForm
        def jacobian(du_, dp_, v, q, w):
            R, u, du, p, dp, er, et = state(w)
            a_r, a_t, b_r, b_t = physics.stress_derivatives(er, et, lam, mu, kin)
            m, J, c = physics.fluid_coefficients(er, et, kin)
            (m_r, m_t), (J_r, J_t), (c_r, c_t) = physics.fluid_derivatives(er, et, kin)
            Lp = s.lp_at(R)
            der, det = du_.grad[0], du_ / R
            ju = (R * R * (a_r * der + a_t * det) * v.grad[0]
                  + (2 * R * (b_r * der + b_t * det) + R * R * (c_r * der + c_t * det) * dp) * v
                  + R * R * c * dp_.grad[0] * v)
            jp = (R * R * ((m_r * der + m_t * det) * dp * q.grad[0] + m * dp_.grad[0] * q.grad[0])
                  - R * R * Lp * (Y - p) * (J_r * der + J_t * det) * q
                  + R * R * J * Lp * dp_ * q)
            return ju + jp

        @LinearForm
        def robin_res(v, q, w):
            et = w.uu / w.x[0]
            _, _, c = physics.fluid_coefficients(0 * et, et, kin)
            return c * G * (w.pp - s.f.p_outer) * q

        @BilinearForm
        def robin_jac(du_, dp_, v, q, w):
            et = w.uu / w.x[0]
            _, _, c = physics.fluid_coefficients(0 * et, et, kin)
            _, _, (c_r, c_t) = physics.fluid_derivatives(0 * et, et, kin)
            return G * (c * dp_ + c_t * du_ / w.x[0] * (w.pp - s.f.p_outer)) * q

        self._res, self._jac, self._rres, self._rjac = residual, jacobian, robin_res, robin_jac

    def _fields(self, basis, x):
        uu, pp = basis.interpolate(x)
        return {"uu": uu, "pp": pp}

    def residual(self, x):
        from skfem import asm
        F = asm(self._res, self.ib, **self._fields(self.ib, x))
        if 0.0 < self.scene.gamma < math.inf:
            F = F + asm(self._rres, self.fb, **self._fields(self.fb, x))
        F[self.D] = x[self.D] - np.array([self.xD[int(d)] for d in self.D])
        return F

    def jacobian(self, x):
        from skfem import asm
        K = asm(self._jac, self.ib, **self._fields(self.ib, x))
        if 0.0 < self.scene.gamma < math.inf:
            K = K + asm(self._rjac, self.fb, **self._fields(self.fb, x))
        keep = np.ones(self.N)
        keep[self.D] = 0.0
        return (sp.diags(keep) @ K + sp.diags(1.0 - keep)).tocsc()

    def admissible(self, x):
        if self.scene.kinematics == "small":
            return True
        f = self._fields(self.ib, x)
        return bool(np.all(f["uu"].grad[0] > -1.0) and np.all(f["uu"] / self.Rq > -1.0))

    def evaluator(self, x):
        """Element-wise evaluation of (u, u′, p, p′) at arbitrary points."""
        edofs = self.bu.element_dofs          # (2 or 3, nel), per-field numbering
        xu, xp = x[self.iu], x[self.ip]

        def interp(R):
            R = np.asarray(R, dtype=float)
            out = {}
            for name, vals in (("u", xu), ("p", xp)):
                v, dv = element_values(self.nodes, edofs, self.degree, vals[None, :], R.ravel())
                out[name], out["d" + name] = v[0].reshape(R.shape), dv[0].reshape(R.shape)
            return out
        return interp


def element_of(verts, R):
    """Index of the element [verts[e], verts[e+1]] holding each R (left element at a node)."""
    return np.clip(np.searchsorted(verts, R, side="left") - 1, 0, verts.size - 2)


def element_values(verts, edofs, degree, vals, R, elem=None):
    """Values and R-derivatives of Lagrange P1/P2 fields ``vals`` (k, ndofs) at R,
    in element ``elem`` (default: the element holding R); returns two (k, len(R)) arrays."""
    R = np.asarray(R, dtype=float)
    e = element_of(verts, R) if elem is None else elem
    h = verts[e + 1] - verts[e]
    xi = (R - verts[e]) / h
    if degree == 1:
        N = np.array([1 - xi, xi])
        dN = np.array([-np.ones_like(xi), np.ones_like(xi)]) / h
    else:
        N = np.array([(1 - xi) * (1 - 2 * xi), xi * (2 * xi - 1), 4 * xi * (1 - xi)])
        dN = np.array([4 * xi - 3, 4 * xi - 1, 4 - 8 * xi]) / h
    loc = vals[:, edofs[:, e]]                 # (k, nloc, len(R))
    return np.einsum("knr,nr->kr", loc, N), np.einsum("knr,nr->kr", loc, dN)


class FEMBackend(Backend):
    serves = frozenset({("finite", "steady"), ("small", "steady"), ("small", "dynamic")})
    default_n = 100
    dynamic_n = 100
    tol_n = 16

    def __init__(self, degree: int = 2):
        if degree not in (1, 2):
            from edema_verify.scene import ValidationError
            raise ValidationError(f"fem degree must be 1 or 2, got {degree}")
        self.degree = degree
        self.name = "fem" if degree == 2 else "fem-p1"
        # P1's max-norm rate is pre-asymptotic (≈1.8 at 640 elements) so only P2 declares it
        self.orders = {"L2": degree + 1.0, "H1": float(degree)}
        if degree == 2:
            self.orders["max"] = 3.0
        # dynamics: u is the exact integral of e = (p + c)/M, so it gains an order in P2
        # (P1's u is held to 2 by c = −3∫r²p); u′ = e − 2u/R follows p's L² order
        self.dynamic_orders = ({"p": {"L2": 2.0, "H1": 1.0}, "u": {"L2": 2.0, "H1": 2.0}} if degree == 1 else
                               {"p": {"max": 3.0, "L2": 3.0, "H1": 2.0}, "u": {"max": 4.0, "L2": 4.0, "H1": 3.0}})

    def _solve_tol(self, scene, tol, **options):
        if scene.regime == "dynamic":       # --tol is the time integrator's rtol
            from .fem_dynamic import solve_dynamic
            return solve_dynamic(scene, self.dynamic_n, self.degree, rtol=tol, name=self.name)
        return super()._solve_tol(scene, tol, **options)

    def _solve(self, scene, n, level=0, guess=None, graded=True, rtol=1e-8, **newton_opts):
        if scene.regime == "dynamic":
            from .fem_dynamic import solve_dynamic
            return solve_dynamic(scene, n * 2 ** level, self.degree, rtol=rtol, name=self.name)
        t0 = time.perf_counter()
        nodes = layer_grid(scene, n, level, graded=graded)
        make = lambda sc: FEMSystem(sc, nodes, self.degree)
        first = make(scene)
        make_cached = lambda sc: first if sc is scene else make(sc)
        warm = None
        if guess is not None:
            g = guess.eval(first.ib.doflocs[0])
            warm = np.where(np.isin(np.arange(first.N), first.iu), g["u"], g["p"])
        t1 = time.perf_counter()
        sysm, res, info = solve_nonlinear(scene, make_cached, lambda st: np.zeros(st.N), warm=warm,
                                          **newton_opts)
        t2 = time.perf_counter()
        interp = sysm.evaluator(res.x)
        locs = sysm.ib.doflocs[0]
        order = np.argsort(locs[sysm.iu])
        R = locs[sysm.iu][order]
        return Solution(scene=scene, backend=self.name, R=R, u=res.x[sysm.iu][order], p=res.x[sysm.ip][order],
                        interpolant=interp, converged=True, message="Newton converged",
                        iterations=res.iterations, residual=res.residual,
                        resolution={"elements": int(nodes.size - 1), "degree": self.degree, "n": n,
                                    "level": level, "nodes": int(R.size)},
                        setup_time=t1 - t0, solve_time=t2 - t1,
                        diagnostics={"newton_step": res.step, "continuation": info["continuation"],
                                     "unknowns": int(sysm.N)})
