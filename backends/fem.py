"""Galerkin backend: Lagrange P1 or P2 for both u and p (scikit-fem elements and quadrature), Newton.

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
node, and the centre is graded (grids.py: s^1.5 for P2, s² for P1) so that u′(0)
keeps the order. Equal order is stable: p obeys its own elliptic mass balance (no
inf–sup pairing as in incompressible flow); P2 is the default (order 3 in L²).

scikit-fem supplies the mesh, the element, its basis functions and the
quadrature (:class:`~edema_verify.backends.fem_common.LagrangeMesh`); the residual
and the consistent Jacobian are assembled from those arrays in a few vectorised
products per Newton step (each ``asm`` of a composite form runs a Python kernel per
pair of local basis functions, 36 per Jacobian for P2, which dominated small solves).

Post-processing: u and p are the element polynomials; u′ and p′ are recovered by
superconvergent patch recovery (:class:`~edema_verify.backends.fem_common.DerivativeRecovery`),
so strains, J and stresses converge at the order of the values.
"""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from edema_verify import physics
from edema_verify.errors import ValidationError
from edema_verify.grids import layer_grid
from edema_verify.newton import solve_nonlinear
from edema_verify.solution import Solution

from .base import Backend
from .fem_common import DerivativeRecovery, LagrangeMesh, at, element_values

__all__ = ["FEMBackend", "FEMSystem"]

#: centre grading per degree (grids.py)
ORIGIN = {1: 2.0, 2: 1.5}


class FEMSystem:
    """The discrete residual F(x), x = (u dofs, p dofs), of one steady scene on one mesh."""

    def __init__(self, scene, mesh: LagrangeMesh, banded=False):
        s = self.scene = scene
        self.banded = banded       # jacobian(): a PermutedBanded matrix (Newton's LAPACK band LU) instead of CSC
        self.mesh = m = mesh
        self.degree = m.degree
        nd = self.nd = m.nd
        self.N = 2 * nd
        self.iu, self.ip = np.arange(nd), nd + np.arange(nd)
        self.locs = np.concatenate([m.locs, m.locs])
        self.Lp = s.lp_at(m.X)
        fo = s.terms
        self.bq = fo.b(m.X) if s.forced else None
        self.qq = fo.q(m.X, self.Lp) if s.forced else None
        end = int(np.flatnonzero(at(m.locs, 1.0))[0])
        start = int(np.flatnonzero(at(m.locs, 0.0))[0])
        self.end = end
        self.xD = {start: 0.0, end: fo.u_outer}
        if math.isinf(s.gamma):
            self.xD[nd + end] = fo.p_outer
        self.D = np.array(sorted(self.xD))
        self.xDv = np.array([self.xD[int(d)] for d in self.D])
        # COO pattern of the four blocks (test i, trial j, element e)
        E = m.edofs
        nl = E.shape[0]
        r = np.broadcast_to(E[:, None, :], (nl, nl, m.nel)).ravel()
        c = np.broadcast_to(E[None, :, :], (nl, nl, m.nel)).ravel()
        rows = np.concatenate([r, r, r + nd, r + nd])
        cols = np.concatenate([c, c + nd, c, c + nd])
        # Dirichlet rows: their element entries stay in the pattern as explicit zeros (a
        # boolean compaction would copy every entry on every Jacobian), the identity is appended;
        # the Robin entries (p_end, p_end) and (p_end, u_end) are appended too
        self._drop = np.flatnonzero(np.isin(rows, self.D))
        e = self.end
        self._robin = 0.0 < s.gamma < math.inf
        extra_r = [nd + e, nd + e] if self._robin else []
        extra_c = [nd + e, e] if self._robin else []
        self._nblock = rows.size
        self._nnz_all = rows.size + self.D.size + len(extra_r)
        # the CSC structure (or, banded, the band slots), built once per mesh and boundary set
        # (both Newton stages share it): entry k of the COO list adds into slot inv[k]
        cache = m.__dict__.setdefault("_csc_patterns", {})
        key = (banded, tuple(int(d) for d in self.D), self._robin)
        if key not in cache:
            rr = np.concatenate([rows, self.D, extra_r]).astype(np.int64)
            cc = np.concatenate([cols, self.D, extra_c]).astype(np.int64)
            if not banded:
                uniq, inv = np.unique(cc * self.N + rr, return_inverse=True)
                cache[key] = (inv, (uniq % self.N).astype(np.int32),
                              np.searchsorted(uniq // self.N, np.arange(self.N + 1)).astype(np.int32))
            else:
                # dofs in mesh order, u and p interleaved: element couplings lie within a narrow band
                rank = np.empty(nd, dtype=np.int64)
                rank[np.argsort(m.locs, kind="stable")] = np.arange(nd)
                new = np.concatenate([2 * rank, 2 * rank + 1])            # old index -> banded index
                perm = np.empty(self.N, dtype=np.int64)
                perm[new] = np.arange(self.N)
                bi, bj = new[rr], new[cc]
                lo, up = int(max(0, (bi - bj).max())), int(max(0, (bj - bi).max()))
                cache[key] = ((up + bi - bj) * self.N + bj, lo, up, perm)
        if banded:
            self._bflat, self._bl, self._bu, self._bperm = cache[key]
        else:
            self._inv, self._indices, self._indptr = cache[key]

    def _state(self, x):
        m = self.mesh
        nd = self.nd
        u, du = m.at_quadrature(x[:nd])
        p, dp = m.at_quadrature(x[nd:])
        R = m.X
        return R, u, p, dp, du, u / R

    def residual(self, x):
        s, m, nd = self.scene, self.mesh, self.nd
        kin = s.kinematics
        R, u, p, dp, er, et = self._state(x)
        Srr, Stt = physics.stresses(er, et, s.lam, s.mu, kin)
        mm, J, c = physics.fluid_coefficients(er, et, kin)
        R2 = R * R
        fu_v = 2 * R * Stt + R2 * c * dp
        fp_v = -R2 * J * self.Lp * (s.Y - p)
        if s.forced:
            fu_v = fu_v - R2 * self.bq
            fp_v = fp_v - R2 * self.qq
        F = np.concatenate([m.integrate(fu_v, R2 * Srr), m.integrate(fp_v, R2 * mm * dp)])
        G = s.gamma
        if 0.0 < G < math.inf:
            e = self.end
            _, _, c1 = physics.fluid_coefficients(0.0 * x[e], x[e], kin)
            F[nd + e] += c1 * G * (x[nd + e] - s.terms.p_outer)
        F[self.D] = x[self.D] - self.xDv
        return F

    def jacobian(self, x):
        s, m, nd = self.scene, self.mesh, self.nd
        kin = s.kinematics
        R, u, p, dp, er, et = self._state(x)
        a_r, a_t, b_r, b_t = physics.stress_derivatives(er, et, s.lam, s.mu, kin)
        mm, J, c = physics.fluid_coefficients(er, et, kin)
        (m_r, m_t), (J_r, J_t), (c_r, c_t) = physics.fluid_derivatives(er, et, kin)
        R2 = R * R
        L = self.Lp * (s.Y - p)
        Kuu = m.block(c_dd=R2 * a_r, c_dv=R * a_t, c_vd=2 * R * b_r + R2 * c_r * dp, c_vv=2 * b_t + R * c_t * dp)
        Kup = m.block(c_vd=R2 * c)
        Kpu = m.block(c_dd=R2 * m_r * dp, c_dv=R * m_t * dp, c_vd=-R2 * L * J_r, c_vv=-R * L * J_t)
        Kpp = m.block(c_dd=R2 * mm, c_vv=R2 * J * self.Lp)
        data = np.empty(self._nnz_all)
        k = Kuu.size
        for i, K in enumerate((Kuu, Kup, Kpu, Kpp)):
            data[i * k:(i + 1) * k] = np.broadcast_to(K, Kuu.shape).ravel()
        data[self._drop] = 0.0
        data[self._nblock:self._nblock + self.D.size] = 1.0
        if self._robin:
            e, G = self.end, s.gamma
            _, _, c1 = physics.fluid_coefficients(0.0 * x[e], x[e], kin)
            _, _, (_, c1_t) = physics.fluid_derivatives(0.0 * x[e], x[e], kin)
            data[-2:] = [c1 * G, G * c1_t * (x[nd + e] - s.terms.p_outer)]
        if self.banded:
            from edema_verify.newton import PermutedBanded
            ab = np.bincount(self._bflat, weights=data, minlength=(self._bl + self._bu + 1) * self.N)
            return PermutedBanded(ab.reshape(self._bl + self._bu + 1, self.N), self._bl, self._bu, self._bperm)
        A = sp.csc_matrix((np.bincount(self._inv, weights=data, minlength=self._indices.size), self._indices,
                           self._indptr), shape=(self.N, self.N))
        A.has_sorted_indices = True
        return A

    def admissible(self, x):
        if self.scene.kinematics == "small":
            return True
        _, _, _, _, er, et = self._state(x)
        return bool(np.all(er > -1.0) and np.all(et > -1.0))

    def evaluator(self, x):
        """(u, u′, p, p′) at any points: element values, recovered derivatives."""
        m, nd = self.mesh, self.nd
        vals = np.vstack([x[:nd], x[nd:]])
        rec = DerivativeRecovery(m, m.layer_of_elements(self.scene), vals, parity=(1.0, -1.0))

        def interp(R):
            R = np.asarray(R, dtype=float)
            flat = R.ravel()
            v, _ = element_values(m.verts, m.edofs, m.degree, vals, flat)
            d = rec(flat)
            return {"u": v[0].reshape(R.shape), "du": d[0].reshape(R.shape),
                    "p": v[1].reshape(R.shape), "dp": d[1].reshape(R.shape)}
        return interp


class FEMBackend(Backend):
    """Lagrange P2 (``fem``, order 3 in L² and max) or P1 (``fem-p1``, order 2) Galerkin,
    steady (Newton) and dynamic small strain (method of lines, fem_dynamic.py)."""
    serves = frozenset({("finite", "steady"), ("small", "steady"), ("small", "dynamic")})
    default_n = 100
    dynamic_n = 100
    tol_n = 32             # 8/16/32 and 16/32/64 were pre-asymptotic on fig3 (every solve costs ~4 ms of overhead)
    max_level = 10         # cap 32·2^10 = 32,768 elements
    options = {"graded": "cluster nodes in boundary layers (default True)",
               "rtol": "dynamic: BDF relative tolerance (default 1e-8)",
               "times": "dynamic --tol: the times the estimate covers",
               "xtol": "Newton step tolerance", "ftol": "Newton backward-error tolerance",
               "maxiter": "Newton iteration cap"}

    def __init__(self, degree: int = 2):
        if degree not in (1, 2):
            raise ValidationError(f"fem degree must be 1 or 2, got {degree}")
        self.degree = degree
        self.name = "fem" if degree == 2 else "fem-p1"
        # P1's max-norm rate is pre-asymptotic (≈1.8 at 640 elements) so only P2 declares it;
        # "H1" is the error of the recovered derivative: O(h^{k+1}) like the values, plus the patch
        # fit's O(h^{k+2}) (P2 still shows 3.1–3.2 at 640 elements): declared as the range (k+1, k+2)
        self.orders = {"L2": degree + 1.0, "H1": (degree + 1.0, degree + 2.0)}
        if degree == 2:
            self.orders["max"] = 3.0
        self.certify_order = degree + 1.0
        # dynamics: u is the exact integral of e = (p + c)/M, so it gains an order in P2
        # (P1's u is held to 2 by c = −3∫r²p); u′ = e − 2u/R follows p's L² order
        self.dynamic_orders = ({"p": {"L2": 2.0, "H1": 1.0}, "u": {"L2": 2.0, "H1": 2.0}} if degree == 1 else
                               {"p": {"max": 3.0, "L2": 3.0, "H1": 2.0}, "u": {"max": 4.0, "L2": 4.0, "H1": 3.0}})
        self.dynamic_certify_order = 2.0 if degree == 1 else 3.0
        self.refinement = (20, range(0, 6)) if degree == 1 else (10, range(0, 7))
        self.dynamic_refinement = (10, range(0, 5)) if degree == 1 else (5, range(0, 5))
        self.tolerances = [1e-4, 1e-5, 1e-6, 1e-7] if degree == 1 else [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9, 1e-10]
        self.dynamic_settings = ([50, 100, 200, 400, 800, 1600] if degree == 1 else [12, 25, 50, 100, 200, 400])

    dynamic_keeps_times = True

    def _solve(self, scene, n, level=0, guess=None, graded=True, rtol=1e-8, times=None, **newton_opts):
        if scene.regime == "dynamic":
            from .fem_dynamic import solve_dynamic
            return solve_dynamic(scene, n * 2 ** level, self.degree, rtol=rtol, name=self.name, times=times)
        t0 = time.perf_counter()
        nodes = layer_grid(scene, n, level, graded=graded, origin=ORIGIN[self.degree])
        mesh = LagrangeMesh(nodes, self.degree)
        first = FEMSystem(scene, mesh, banded=True)
        make = lambda sc: first if sc is scene else FEMSystem(sc, mesh, banded=True)
        warm = None
        if guess is not None:
            g = guess.eval(mesh.locs)
            warm = np.concatenate([g["u"], g["p"]])
        t1 = time.perf_counter()
        sysm, res, info = solve_nonlinear(scene, make, lambda st: np.zeros(st.N), warm=warm, **newton_opts)
        t2 = time.perf_counter()
        interp = sysm.evaluator(res.x)
        order = np.argsort(mesh.locs)
        R = mesh.locs[order]
        t3 = time.perf_counter()
        return Solution(scene=scene, backend=self.name, R=R, u=res.x[:sysm.nd][order], p=res.x[sysm.nd:][order],
                        interpolant=interp, message="Newton converged",
                        iterations=res.iterations, backward_error=res.residual,
                        resolution={"elements": int(nodes.size - 1), "degree": self.degree, "n": n,
                                    "level": level, "nodes": int(R.size)},
                        setup_time=(t1 - t0) + (t3 - t2), solve_time=t2 - t1,
                        diagnostics={"newton_step": res.step, "continuation": info["continuation"],
                                     "unknowns": int(sysm.N)})
