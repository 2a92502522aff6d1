"""Second-order vertex-centred finite volumes (the ``fd`` backend).

Nodes 0 = R_0 < … < R_N = 1 with every interface a node; node i owns the
control volume [R_{i−½}, R_{i+½}] (midpoints; R_{−½} = 0, R_{N+½} = 1), split
at R_i into left/right parts of reference volume V^L, V^R = ∫ R² dR, so an Lp
jump at a node is integrated exactly by side. Per node, with the residuals of
:mod:`edema_verify.scene`:

    mass      Φ_{i+½} − Φ_{i−½} + Ĵ_i (Y − p_i)(Lp_L V^L + Lp_R V^R) + q_L V^L + q_R V^R = 0,
              Φ_{j+½} = R_{j+½}² m̂ (p_{j+1} − p_j)/h_j,   Φ_{−½} = 0 (regularity),
              Φ_{N+½} = −ĉ_N Γ (p_N − p_outer)   (Robin; Γ = ∞: p_N = p_outer)
    momentum  [R² S_RR]_{i−½}^{i+½} − (R_{i+½}² − R_{i−½}²) S_ΘΘ,i
              − ĉ_i (V^L p′_{i−½} + V^R p′_{i+½}) + b_i (V^L + V^R) = 0,
              u_0 = 0, u_N = u_outer.

Midpoint strains use (u_{j+1} − u_j)/h_j and u_{j+½}/R_{j+½}; nodal strains the
three-point derivative (odd reflection u_{−1} = −u_1 at R = 0, one-sided at
R = 1). The Jacobian is exact: assembled in LAPACK band storage from the physics core's
derivatives (:meth:`FDSystem.jacobian`; Taylor-tested against complex step). Unknowns are
interleaved (u_0, p_0, u_1, p_1, …) so the Jacobian is banded.
"""
from __future__ import annotations

import math
import time

import numpy as np
import scipy.sparse as sp

from edema_verify import physics
from edema_verify.grids import layer_grid
from edema_verify.newton import solve_nonlinear
from edema_verify.solution import LayerSpline, Solution

from .base import Backend

__all__ = ["FDBackend", "FDSystem"]

#: centre grading (grids.py): removes the h² log h of the centre strains, so Richardson extrapolates
ORIGIN = 1.5


def _node_pattern(N):
    """Sparsity of the interleaved Jacobian: node i couples to i-1..i+1, node N also to N-2 (no
    product code needs it since the Jacobian is assembled in band storage; the tests bound the
    exact Jacobian's nonzeros by it)."""
    ni = np.arange(N + 1)
    rows, cols = [], []
    for d in (-1, 0, 1):
        ok = (ni + d >= 0) & (ni + d <= N)
        for a in (0, 1):
            for b in (0, 1):
                rows.append(2 * ni[ok] + a); cols.append(2 * (ni[ok] + d) + b)
    rows.append(np.array([2 * N, 2 * N, 2 * N + 1, 2 * N + 1]))
    cols.append(np.array([2 * N - 4, 2 * N - 3, 2 * N - 4, 2 * N - 3]))
    r, c = np.concatenate(rows), np.concatenate(cols)
    return sp.csc_matrix((np.ones(r.size), (r, c)), shape=(2 * N + 2, 2 * N + 2))


class FDSystem:
    """The discrete residual F(x) of one steady scene on one grid."""

    def __init__(self, scene, R, jac=None):
        self.scene = s = scene
        self.R = R = np.asarray(R, dtype=float)
        N = R.size - 1
        self.N = N
        h = np.diff(R)
        self.h = h
        self.Rm = Rm = 0.5 * (R[:-1] + R[1:])
        lo = np.concatenate([[0.0], Rm])
        hi = np.concatenate([Rm, [1.0]])
        self.VL = (R ** 3 - lo ** 3) / 3.0
        self.VR = (hi ** 3 - R ** 3) / 3.0
        self.A2 = hi ** 2 - lo ** 2                    # ∫ 2R dR over the control volume
        cell_lp = s.lp_at(Rm)
        self.LpL = np.concatenate([[0.0], cell_lp])
        self.LpR = np.concatenate([cell_lp, [0.0]])
        fo = s.terms
        self.qV = (fo.q(R, self.LpL) * self.VL + fo.q(R, self.LpR) * self.VR) if s.forced else 0.0
        self.bV = fo.b(R) * (self.VL + self.VR) if s.forced else 0.0
        # three-point derivative weights (interior), one-sided at R = 1
        hL, hR = h[:-1], h[1:]
        self.wp = hL / (hR * (hL + hR))
        self.wm = hR / (hL * (hL + hR))
        d1, d2 = h[-1], h[-1] + h[-2]
        self.wN = (1.0 / d1 + 1.0 / d2, -d2 / (d1 * (d2 - d1)), d1 / (d2 * (d2 - d1)))
        # node strains as stencils: er_n,i = Σ_d Er[d, i] u_{i+d}, et_n,i = Σ_d Et[d, i] u_{i+d}, d = −2…1
        Er, Et = np.zeros((4, N + 1)), np.zeros((4, N + 1))
        Er[3, 0] = Et[3, 0] = 1.0 / h[0]                 # R = 0: u′ ≈ u_1/h_0 and et = u′
        Er[1, 1:-1], Er[2, 1:-1], Er[3, 1:-1] = -self.wm, self.wm - self.wp, self.wp
        Et[2, 1:] = 1.0 / R[1:]
        Er[2, -1], Er[1, -1], Er[0, -1] = self.wN
        self._Er, self._Et = Er, Et
        self._jac = jac

    def split(self, x):
        return x[0::2], x[1::2]

    def node_strains(self, u):
        du = np.empty_like(u)
        du[0] = u[1] / self.h[0]
        du[1:-1] = self.wp * (u[2:] - u[1:-1]) + self.wm * (u[1:-1] - u[:-2])
        a, b, c = self.wN
        du[-1] = a * u[-1] + b * u[-2] + c * u[-3]
        return physics.strains(self.R, u, du)

    def mid_strains(self, u):
        return np.diff(u) / self.h, 0.5 * (u[:-1] + u[1:]) / self.Rm

    def residual(self, x):
        s = self.scene
        kin = s.kinematics
        u, p = self.split(x)
        er_m, et_m = self.mid_strains(u)
        er_n, et_n = self.node_strains(u)
        m_m, _, _ = physics.fluid_coefficients(er_m, et_m, kin)
        _, J_n, c_n = physics.fluid_coefficients(er_n, et_n, kin)
        dp = np.diff(p) / self.h
        flux = self.Rm ** 2 * m_m * dp
        src = J_n * (s.Y - p) * (self.LpL * self.VL + self.LpR * self.VR) + self.qV
        Fp = src + np.concatenate([flux, [0.0]]) - np.concatenate([[0.0], flux])
        G = s.gamma
        pout = s.terms.p_outer
        if math.isinf(G):
            Fp[-1] = p[-1] - pout
        else:
            Fp[-1] = (Fp[-1] - c_n[-1] * G * (p[-1] - pout)) / (1.0 + G)
        Srr_m, _ = physics.stresses(er_m, et_m, s.lam, s.mu, kin)
        _, Stt_n = physics.stresses(er_n, et_n, s.lam, s.mu, kin)
        T = self.Rm ** 2 * Srr_m
        coup = c_n[1:-1] * (self.VL[1:-1] * dp[:-1] + self.VR[1:-1] * dp[1:])
        Fu = np.empty_like(u)
        Fu[1:-1] = np.diff(T) - self.A2[1:-1] * Stt_n[1:-1] - coup
        if s.forced:
            Fu[1:-1] += self.bV[1:-1]
        Fu[0] = u[0]
        Fu[-1] = u[-1] - s.terms.u_outer
        F = np.empty_like(x)
        F[0::2], F[1::2] = Fu, Fp
        return F

    def jacobian(self, x):
        """The exact Jacobian, assembled in band storage (interleaved unknowns: 5 below, 3 above
        the diagonal) from the physics core's derivatives (Taylor-tested against complex step)."""
        if self._jac is not None:
            return self._jac(self.residual, x)
        from edema_verify.newton import Banded
        s, N, h, Rm = self.scene, self.N, self.h, self.Rm
        kin = s.kinematics
        u, p = self.split(x)
        er_m, et_m = self.mid_strains(u)
        er_n, et_n = self.node_strains(u)
        (m_r, m_t), _, _ = physics.fluid_derivatives(er_m, et_m, kin)
        m_m = physics.fluid_coefficients(er_m, et_m, kin)[0]
        _, (J_r, J_t), (c_r, c_t) = physics.fluid_derivatives(er_n, et_n, kin)
        _, J_n, c_n = physics.fluid_coefficients(er_n, et_n, kin)
        Sr_r, Sr_t, _, _ = physics.stress_derivatives(er_m, et_m, s.lam, s.mu, kin)
        _, _, St_r, St_t = physics.stress_derivatives(er_n, et_n, s.lam, s.mu, kin)
        dp = np.diff(p) / h
        L, U = 5, 3
        ab = np.zeros((L + U + 1, 2 * (N + 1)))
        nodes = np.arange(N + 1)
        mids = np.arange(N)

        def put(rows, cols, vals):
            """A[rows, cols] += vals for rows, cols in one arithmetic progression (one diagonal,
            so one band row: a strided slice, no fancy indexing)."""
            if cols.size == 0:
                return
            step = int(cols[1] - cols[0]) if cols.size > 1 else 1
            ab[U + int(rows[0]) - int(cols[0]), int(cols[0]):int(cols[-1]) + 1:step] += vals

        def node_u(row_of, i, d_r, d_t):
            """Row quantity depending on node strains at nodes i: d_r ∂er_n + d_t ∂et_n."""
            for d in range(4):
                k = i + d - 2
                ok = (k >= 0) & (k <= N)
                put(row_of(i[ok]), 2 * k[ok], d_r[ok] * self._Er[d, i[ok]] + d_t[ok] * self._Et[d, i[ok]])

        def mid_u(row_of, j, sign, d_r, d_t):
            """Row quantity depending on the midpoint strains of interval j (nodes j, j+1)."""
            put(row_of(j), 2 * j, sign * (-d_r / h[j] + 0.5 * d_t / Rm[j]))
            put(row_of(j), 2 * j + 2, sign * (d_r / h[j] + 0.5 * d_t / Rm[j]))

        prow = lambda i: 2 * i + 1
        urow = lambda i: 2 * i
        W = self.LpL * self.VL + self.LpR * self.VR
        # mass: J_n (Y − p) W + flux_i − flux_{i−1}, flux_j = Rm_j² m_m,j dp_j
        put(prow(nodes), 2 * nodes + 1, -J_n * W)
        node_u(prow, nodes, (s.Y - p) * W * J_r, (s.Y - p) * W * J_t)
        g = Rm ** 2 * m_m / h
        for sign, row_of in ((1.0, prow), (-1.0, lambda j: prow(j + 1))):
            put(row_of(mids), 2 * mids + 3, sign * g)
            put(row_of(mids), 2 * mids + 1, -sign * g)
            mid_u(row_of, mids, sign, Rm ** 2 * dp * m_r, Rm ** 2 * dp * m_t)
        G = s.gamma
        last = prow(N)
        cols = np.arange(max(0, last - L), min(ab.shape[1], last + U + 1))
        if math.isinf(G):                                                # p_N = p_outer
            ab[U + last - cols, cols] = 0.0
            ab[U, last] = 1.0
        else:                                                            # (row − c_n Γ (p_N − p_outer))/(1 + Γ)
            pout = s.terms.p_outer
            ab[U + last - cols, cols] /= 1.0 + G
            ab[U, last] -= G * c_n[-1] / (1.0 + G)
            k = G * (p[-1] - pout) / (1.0 + G)
            node_u(prow, np.array([N]), -k * c_r[-1:], -k * c_t[-1:])
        # momentum at interior nodes: T_i − T_{i−1} − A2_i S_ΘΘ,n − c_n (VL dp_{i−1} + VR dp_i)
        inner = nodes[1:-1]
        T_r, T_t = Rm ** 2 * Sr_r, Rm ** 2 * Sr_t
        mid_u(urow, inner, 1.0, T_r[inner], T_t[inner])                # T_i: interval i
        mid_u(lambda j: urow(j + 1), inner - 1, -1.0, T_r[inner - 1], T_t[inner - 1])   # −T_{i−1}
        A2 = self.A2[inner]
        node_u(urow, inner, -A2 * St_r[inner], -A2 * St_t[inner])
        VL, VR = self.VL[inner], self.VR[inner]
        cn = c_n[inner]
        put(urow(inner), 2 * inner - 1, cn * VL / h[inner - 1])
        put(urow(inner), 2 * inner + 1, -cn * (VL / h[inner - 1] - VR / h[inner]))
        put(urow(inner), 2 * inner + 3, -cn * VR / h[inner])
        coup = VL * dp[inner - 1] + VR * dp[inner]
        node_u(urow, inner, -coup * c_r[inner], -coup * c_t[inner])
        ab[U, 0] = 1.0                                                   # u_0 = 0, u_N = u_outer
        ab[U, 2 * N] = 1.0
        return Banded(ab, L, U)

    def admissible(self, x):
        if self.scene.kinematics == "small":
            return True
        u, _ = self.split(x)
        er_m, et_m = self.mid_strains(u)
        _, et_n = self.node_strains(u)
        return bool(np.all(er_m > -1.0) and np.all(et_m > -1.0) and np.all(et_n > -1.0))

    def pack(self, u, p):
        x = np.empty(2 * (self.N + 1))
        x[0::2], x[1::2] = u, p
        return x


class FDBackend(Backend):
    """Second-order vertex-centred finite volumes (steady) and a cell-centred method of
    lines (dynamic small strain, fd_dynamic.py). ``--tol`` returns the Richardson-
    extrapolated answer when it certifies better than the plain one."""
    name = "fd"
    serves = frozenset({("finite", "steady"), ("small", "steady"), ("small", "dynamic")})
    orders = {"max": 2.0, "L2": 2.0}
    dynamic_orders = {"p": {"max": 2.0, "L2": 2.0}, "u": {"max": 2.0, "L2": 2.0}}
    default_n = 400
    dynamic_n = 200
    tol_n = 100            # the first triple 100/200/400 is asymptotic on fig3 (25/50/100 was not in the maxima)
    dynamic_tol_n = 50
    max_level = 12         # cap 100·2^12 = 409,600 cells
    extrapolate = True
    options = {"graded": "cluster nodes in boundary layers (default True)",
               "rtol": "dynamic: BDF relative tolerance (default 1e-8)",
               "xtol": "Newton step tolerance", "ftol": "Newton backward-error tolerance",
               "maxiter": "Newton iteration cap"}
    refinement = (20, range(0, 6))
    dynamic_refinement = (10, range(0, 5))
    tolerances = [1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9]
    dynamic_settings = [100, 200, 400, 800, 1600, 3200]

    dynamic_keeps_times = True

    def _solve(self, scene, n, level=0, guess=None, graded=True, rtol=1e-8, times=None, **newton_opts):
        if scene.regime == "dynamic":
            from .fd_dynamic import solve_dynamic
            return solve_dynamic(scene, n * 2 ** level, rtol=rtol, times=times)
        t0 = time.perf_counter()
        R = layer_grid(scene, n, level, graded=graded, origin=ORIGIN)
        first = FDSystem(scene, R)
        make = lambda sc: first if sc is scene else FDSystem(sc, R)
        zeros = lambda st: np.zeros(2 * (st.N + 1))
        warm = None
        if guess is not None:
            g = guess.eval(R)
            warm = np.empty(2 * R.size)
            warm[0::2], warm[1::2] = g["u"], g["p"]
        t1 = time.perf_counter()
        sysm, res, info = solve_nonlinear(scene, make, zeros, warm=warm, **newton_opts)
        u, p = sysm.split(res.x)
        t2 = time.perf_counter()
        interp = LayerSpline(scene, R, {"u": u, "p": p})
        t3 = time.perf_counter()
        return Solution(scene=scene, backend=self.name, R=R, u=u, p=p, interpolant=interp,
                        message="Newton converged", iterations=res.iterations,
                        backward_error=res.residual, resolution={"nodes": int(R.size), "n": n, "level": level,
                                                                 "cells": int(R.size - 1)},
                        setup_time=(t1 - t0) + (t3 - t2), solve_time=t2 - t1,
                        diagnostics={"newton_step": res.step, "continuation": info["continuation"],
                                     "unknowns": int(2 * R.size)})
