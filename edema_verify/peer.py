"""The peer: what a user writes without the suite, timed beside the backends.

A plain ``scipy.integrate.solve_bvp`` script for the steady problem: the first-order
system of shared/NOTES-numerics.md §0 (y = [a = f/R, σ = S_RR, p, z = a²p′/f′] per
layer, finite strain; [u/R, σ_rr, p, p′] in small strain), the layers stacked on
s ∈ [0, 1] with continuity conditions, the singular −2z/R term as solve_bvp's S,
default settings otherwise: forward-difference Jacobians, a uniform 11-node
initial mesh, a constant guess, no variable scaling, no continuation. It is a
timing baseline in the work-precision diagrams, not a backend (nothing is verified
beyond solve_bvp's own status), so it lives outside the registry.
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["peer_solve", "PeerSolution"]


class PeerSolution:
    """The peer's answer with the Solution interface the comparisons need."""

    def __init__(self, scene, sol, layers):
        self.scene, self._sol, self._layers = scene, sol, layers
        self.R = np.unique(np.concatenate([a + (c - a) * sol.x for a, c, _ in layers]))
        self.resolution = {"nodes": int(sol.x.size)}
        self.error_estimate = None

    def eval(self, R):
        from .solution import layer_index
        s = self.scene
        R = np.asarray(R, dtype=float)
        flat = R.ravel()
        idx = layer_index(s, flat)
        out = {k: np.empty_like(flat) for k in ("u", "du", "p", "dp")}
        for i, (a, c, Lp) in enumerate(self._layers):
            sel = idx == i
            if not np.any(sel):
                continue
            y = self._sol.sol((flat[sel] - a) / (c - a))[4 * i:4 * i + 4]
            u, du, p, dp = _fields(s, flat[sel], y)
            out["u"][sel], out["du"][sel], out["p"][sel], out["dp"][sel] = u, du, p, dp
        return {k: v.reshape(R.shape) for k, v in out.items()}

    def fields(self, R):
        from .physics import derived
        e = self.eval(R)
        s = self.scene
        return derived(np.asarray(R, float), e["u"], e["du"], e["p"], s.lam, s.mu, s.kinematics)

    def periphery(self):
        from .physics import periphery_maxima
        return periphery_maxima(self.fields, self.scene.edges[0] if self.scene.edges else 0.0, 1.0)

    def outflow(self):
        from .solution import Solution
        return Solution.outflow(self)


def _stretch(s, a, sig):
    lam, mu = s.lam, s.mu
    c = lam * a ** 2 + sig
    return (c + np.sqrt(c * c + 4 * mu * (mu + lam * a ** 4))) / (2 * (mu + lam * a ** 4))


def _fields(s, R, y):
    if s.kinematics == "small":
        et, sig, p, dp = y
        du = (sig - 2 * s.lam * et) / (s.lam + 2 * s.mu)
        return R * et, du, p, dp
    a, sig, p, z = y
    b = _stretch(s, a, sig)
    return R * (a - 1), b - 1, p, b * z / a ** 2


def _rhs(s, R, y, Lp, core):
    lam, mu, Y = s.lam, s.mu, s.Y
    Rs = np.where(R > 0, R, 1.0)
    if s.kinematics == "small":
        et, sig, p, dp = y
        er = (sig - 2 * lam * et) / (lam + 2 * mu)
        stt = lam * (er + 2 * et) + 2 * mu * et
        d_et = np.where(R > 0, (er - et) / Rs, 0.0)
        d_sig = np.where(R > 0, -2 * (sig - stt) / Rs, 0.0) + dp
        d_dp = -Lp * (Y - p) - (0.0 if core else 2 * dp / Rs)
        return np.array([d_et, d_sig, dp, d_dp])
    a, sig, p, z = y
    b = _stretch(s, a, sig)
    J = a * a * b
    stt = (mu * (a * a - 1) + lam * J * (J - 1)) / a
    da = np.where(R > 0, (b - a) / Rs, 0.0)
    ds = np.where(R > 0, -2 * (sig - stt) / Rs, 0.0) + b * z
    dz = -Lp * (Y - p) * a * a * b - (0.0 if core else 2 * z / Rs)
    return np.array([da, ds, b * z / a ** 2, dz])


def peer_solve(scene, tol=1e-3, max_nodes=100000):
    """solve_bvp with default settings at residual tolerance ``tol``; raises RuntimeError if it fails."""
    from scipy.integrate import solve_bvp
    s = scene
    layers = s.layers
    nl = len(layers)
    S = np.zeros((4 * nl, 4 * nl))
    S[3, 3] = -2.0
    lam, mu, G = s.lam, s.mu, s.gamma

    def fun(x, y):
        out = np.empty_like(y)
        for i, (a, c, Lp) in enumerate(layers):
            w = c - a
            out[4 * i:4 * i + 4] = w * _rhs(s, a + w * x, y[4 * i:4 * i + 4], Lp, core=(i == 0))
        return out

    def bc(ya, yb):
        if s.kinematics == "small":
            res = [ya[1] - (3 * lam + 2 * mu) * ya[0], ya[3]]
        else:
            a0 = ya[0]
            res = [ya[1] - (mu * (a0 * a0 - 1) + lam * a0 ** 3 * (a0 ** 3 - 1)) / a0, ya[3]]
        for i in range(1, nl):
            res.extend(ya[4 * i:4 * i + 4] - yb[4 * (i - 1):4 * i])
        one = 0.0 if s.kinematics == "small" else 1.0
        res.append(yb[-4] - one)
        if math.isinf(G):
            res.append(yb[-2])
        else:
            c1 = 1.0 if s.kinematics == "small" else yb[-4] ** 2
            res.append(yb[-1] + G * c1 * yb[-2])
        return np.array(res)

    x = np.linspace(0, 1, 11)
    y0 = np.zeros((4 * nl, x.size))
    if s.kinematics == "finite":
        y0[0::4] = 1.0
    sol = solve_bvp(fun, bc, x, y0, S=S, tol=tol, max_nodes=max_nodes)
    if sol.status != 0:
        raise RuntimeError(f"peer solve_bvp: status {sol.status}: {sol.message}")
    return PeerSolution(scene, sol, layers)
