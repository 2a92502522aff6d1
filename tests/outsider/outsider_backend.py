"""A third-party backend written only against edema-verify's public contract
(edema_verify.backends.base.Backend, edema_verify.solution.Solution): small-strain steady
scenes by second-order finite volumes, from scratch.

p solves −(r² p′)′ = r² Lp (Y − p) + r² q by vertex-centred finite volumes on a grid
with a node at every interface (control volumes split there, so an Lp jump is
integrated exactly by side), p′(0) = 0, and −p′(1) = Γ (p(1) − p_outer) (Γ = ∞:
p(1) = p_outer). The momentum balance M e′ = p′ − b integrates exactly,
M e = p − B + c with B = ∫₀^r b, c fixed by u(1) = u_outer, and u = r⁻² ∫ s² e ds
(trapezoidal rule); u′ = e − 2u/r (u′(0) = e(0)/3). --tol comes from the base
class (Richardson on nested grids).
"""
import math

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.interpolate import CubicSpline

from edema_verify.backends.base import Backend
from edema_verify.solution import Solution


class OutsiderBackend(Backend):
    """Small-strain steady finite volumes, second order."""
    name = "outsider"
    serves = frozenset({("small", "steady")})
    orders = {"max": 2.0, "L2": 2.0}
    default_n = 200
    tol_n = 25
    refinement = (20, range(0, 6))

    # ---- the pieces a broken variant overrides -----------------------------------------
    def grid(self, scene, n):
        """Nodes: n cells per unit length, uniform in each layer, every interface a node."""
        b = scene.bounds
        return np.unique(np.concatenate([np.linspace(b[i], b[i + 1], max(2, int(round(n * (b[i + 1] - b[i])))) + 1)
                                         for i in range(len(b) - 1)]))

    def centre_volume(self, R):
        """Reference volume ∫₀^{R₁/2} r² dr of the centre node's control volume."""
        return (0.5 * R[1]) ** 3 / 3.0

    def robin_sign(self):
        return 1.0

    def cell_weights(self, a, b):
        """(Wa, Wb): ∫_a^b s² g ds = Wa g(a) + Wb g(b), exact for linear g (the trapezoid rule has an
        O(1) relative error in the first cell, which makes u first order at the centre)."""
        Wb = ((b ** 4 - a ** 4) / 4 - a * (b ** 3 - a ** 3) / 3) / (b - a)
        return (b ** 3 - a ** 3) / 3 - Wb, Wb

    # ---- the solve -------------------------------------------------------------------------
    def pressure(self, scene, R):
        N = R.size - 1
        h = np.diff(R)
        Rm = 0.5 * (R[:-1] + R[1:])
        lo, hi = np.concatenate([[0.0], Rm]), np.concatenate([Rm, [1.0]])
        VL, VR = (R ** 3 - lo ** 3) / 3.0, (hi ** 3 - R ** 3) / 3.0
        VL[0] = 0.0
        VR[0] = self.centre_volume(R)
        lp = np.asarray(scene.Lp)[np.searchsorted(np.array(scene.edges), Rm)]
        LpL, LpR = np.concatenate([[0.0], lp]), np.concatenate([lp, [0.0]])
        src = LpL * VL + LpR * VR                       # ∫ Lp r² over the control volume, by side
        k = Rm ** 2 / h                                  # face conductances
        main = src.copy()
        main[:-1] += k
        main[1:] += k
        A = sp.diags([main, -k, -k], [0, 1, -1], format="lil")
        b = scene.Y * src
        fo = scene.forcing
        if fo is not None and fo.mass is not None:       # manufactured source, by side of the node
            b = b + np.asarray(fo.mass(R, LpL, 0.0)) * VL + np.asarray(fo.mass(R, LpR, 0.0)) * VR
        p_out = 0.0 if fo is None else fo.p_outer
        G = scene.gamma
        if math.isinf(G):
            A[N, :] = 0.0
            A[N, N] = 1.0
            b[N] = p_out
        else:
            A[N, N] += self.robin_sign() * G           # outflow Γ (p(1) − p_outer) through R = 1
            b[N] += self.robin_sign() * G * p_out
        return spla.spsolve(A.tocsc(), b)

    def _solve(self, scene, n, level=0, guess=None):
        fo = scene.forcing
        if fo is not None and fo.momentum is not None and scene.kinematics != "small":
            from edema_verify.errors import Unsupported
            raise Unsupported("outsider: small strain only")
        R = self.grid(scene, n * 2 ** level)
        p = self.pressure(scene, R)
        M = scene.lam + 2.0 * scene.mu
        w = np.diff(R) / 2.0
        cum = lambda f: np.concatenate([[0.0], np.cumsum(w * (f[:-1] + f[1:]))])       # ∫₀^r f (trapezoid)
        bf = np.zeros_like(R) if fo is None or fo.momentum is None else np.asarray(fo.momentum(R, 0.0)) + 0 * R
        B = cum(bf)
        Wa, Wb = self.cell_weights(R[:-1], R[1:])
        g = p - B
        I = np.concatenate([[0.0], np.cumsum(Wa * g[:-1] + Wb * g[1:])])              # ∫₀^r s² (p − B)
        u_out = 0.0 if fo is None else fo.u_outer
        c = 3.0 * (M * u_out - I[-1])
        safe = np.where(R > 0, R, 1.0)
        u = np.where(R > 0, (I + c * R ** 3 / 3.0) / (M * safe ** 2), 0.0)
        u[-1] = u_out
        pieces = []
        b = scene.bounds
        for i in range(len(b) - 1):
            sel = (R >= b[i] - 1e-15) & (R <= b[i + 1] + 1e-15)
            pieces.append((CubicSpline(R[sel], p[sel]), CubicSpline(R[sel], u[sel]), CubicSpline(R[sel], B[sel])))

        def interp(x):
            x = np.asarray(x, dtype=float)
            flat = x.ravel()
            out = {k: np.empty_like(flat) for k in ("u", "du", "p", "dp")}
            idx = np.clip(np.searchsorted(np.array(scene.edges), flat, side="left"), 0, len(pieces) - 1)
            for i, (sp_p, sp_u, sp_B) in enumerate(pieces):
                s = idx == i
                r = flat[s]
                pv, uv = sp_p(r), sp_u(r)
                e = (pv - sp_B(r) + c) / M
                rs = np.where(r > 0, r, 1.0)
                out["p"][s], out["dp"][s], out["u"][s] = pv, sp_p(r, 1), uv
                out["du"][s] = np.where(r > 0, e - 2.0 * uv / rs, e / 3.0)
            return {k: v.reshape(x.shape) for k, v in out.items()}
        return Solution(scene=scene, backend=self.name, R=R, u=u, p=p, interpolant=interp,
                        message="direct sparse solve", resolution={"n": n, "level": level, "cells": int(R.size - 1)})
