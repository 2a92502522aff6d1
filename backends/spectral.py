"""Piecewise Chebyshev collocation (the ``spectral`` backend): the accuracy anchor.

Each Lp layer is one or more *pieces*; a layer whose boundary layers are thin
(√Lp̄ · width > 16) is split geometrically towards every end that carries one
(interfaces and R = 1, never R = 0), so no piece sees more than a few decay
lengths. On each piece u and p are polynomials given by their values at the
N + 1 Chebyshev–Lobatto points; D is the Chebyshev differentiation matrix.
At the interior points the strong form (the scene's residual divided by R²):

    momentum  S_RR′ + 2 (S_RR − S_ΘΘ)/R − ĉ p′ + b = 0
    mass      Φ′ + 2Φ/R + Ĵ Lp (Y − p) + q = 0,       Φ = m̂ p′,

with er = Du, et = u/R (= Du at R = 0). The end-point rows are replaced by the
conditions (row replacement): at R = 0 the symmetry conditions u = 0, p′ = 0
(no 1/R term is ever evaluated there); at a piece junction continuity of u
and p (left piece's last row) and of the traction S_RR and the flux Φ (right
piece's first row); at R = 1 u = u_outer and Φ + ĉ Γ (p − p_outer) = 0 (scaled
by 1/(1 + Γ); Γ = ∞: p = p_outer).

The Jacobian is assembled analytically from :mod:`edema_verify.physics`
derivatives as dense blocks (Taylor-tested); the shared Newton and load
continuation solve it. ``--tol`` chooses N per piece by the plateau rule on
the Chebyshev coefficients of u and p: N grows until the envelope of the
trailing sixth of the coefficients, relative to the field scale, is ≤ tol,
and so is the change from the previous N (the larger of the two is the
reported estimate). If both level off (rounding plateau) above tol, the solve
fails loudly.
"""
from __future__ import annotations

import functools
import math
import time

import numpy as np

from edema_verify import physics
from edema_verify.certify import SAFETY
from edema_verify.errors import ConvergenceError, ValidationError
from edema_verify.newton import solve_nonlinear
from edema_verify.norms import SCALE_FLOOR
from edema_verify.solution import Solution

from .base import Backend

__all__ = ["SpectralBackend", "SpectralSystem", "pieces", "cheb", "cheb_coefficients"]

STIFF = 16.0            # √Lp · width above which a layer is split
N_MAX = 256             # points per piece before giving up
MARGIN = 2.0            # --tol: the next N aims its predicted estimate at tol / MARGIN
#: near the rounding level each estimate is at least this × the change one more Newton correction makes:
#: that change is itself rounding noise (its size varied 2.4× between two implementations of the same
#: residual; stress case Lp̄ = 1e-6, Γ̄ = 1e-8: true error 7.8e-9 against 2 × 3.8e-9)
ROUNDING_SAFETY = 4.0
#: quantities that need only u and u/R (their errors grow more slowly with N than the tails' N²)
DISPLACEMENT_VALUES = frozenset({"u", "f", "strain_t", "max_stretch_t"})


@functools.lru_cache(maxsize=64)
def cheb(N):
    """Lobatto points x_j = −cos(πj/N) (ascending) and the differentiation matrix (cached;
    callers must not modify them)."""
    if N == 0:
        return np.array([0.0]), np.zeros((1, 1))
    j = np.arange(N + 1)
    x = -np.cos(np.pi * j / N)
    c = np.where((j == 0) | (j == N), 2.0, 1.0) * (-1.0) ** j
    dx = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (dx + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))                    # negative-sum trick: exact for constants
    return x, D


def cheb_coefficients(values):
    """Chebyshev coefficients of the interpolant of values at the Lobatto points (DCT-I);
    ``values`` (N+1,) or (N+1, k) for k fields at once."""
    v = np.asarray(values, dtype=float)
    return _dct_matrix(v.shape[0] - 1) @ v


@functools.lru_cache(maxsize=64)
def _dct_matrix(N):
    """C with c = C v: the DCT-I of values at the ascending Lobatto points x_j = −cos(πj/N),
    c_k = (2/N) Σ″_j v_j T_k(x_j) (Σ″: halved end terms; c_0, c_N halved once more)."""
    if N == 0:
        return np.ones((1, 1))
    j = np.arange(N + 1)
    C = (2.0 / N) * np.cos(np.pi * np.outer(j, N - j) / N)        # T_k(x_j) = cos(πk(N − j)/N)
    C[:, [0, N]] *= 0.5
    C[[0, N]] *= 0.5
    return C


def pieces(scene):
    """(a, b, Lp) per piece: each layer, split towards its boundary-layer ends when stiff."""
    out = []
    for i, (a, b, Lp) in enumerate(scene.layers):
        k = math.sqrt(Lp)
        w = b - a
        if k * w <= STIFF:
            out.append((a, b, Lp))
            continue
        left = i > 0                                # R = 0 carries no boundary layer
        right = True
        cuts = {a, b}
        d = 4.0 / k
        span = w / 2 if left else w
        while d < span * 0.75:
            if right:
                cuts.add(b - d)
            if left:
                cuts.add(a + d)
            d *= 4.0
        pts = sorted(cuts)
        out.extend((lo, hi, Lp) for lo, hi in zip(pts, pts[1:]))
    return out


class _Piece:
    def __init__(self, a, b, Lp, N):
        x, D = cheb(N)
        self.a, self.b, self.Lp, self.N = a, b, Lp, N
        self.R = a + (b - a) * (x + 1.0) / 2.0
        self.R[0], self.R[-1] = a, b
        self.D = D * (2.0 / (b - a))
        self.centre = a == 0.0
        self.safeR = np.where(self.R > 0, self.R, 1.0)
        # ∂et/∂u: diag(1/R), with the regular limit et = u′ at R = 0
        self.Et = np.diag(1.0 / self.safeR)
        if self.centre:
            self.Et[0] = self.D[0]

    def chebyshev(self, vals):
        """Chebyshev coefficients (N+1, k) of the interpolants of nodal ``vals`` (k, N+1)."""
        return cheb_coefficients(np.asarray(vals).T)

    def evaluate(self, vals, R):
        """The interpolants of nodal ``vals`` (N+1, k) at R, shape (k, len(R)), by the
        barycentric formula for the Lobatto points (weights (−1)^j, halved at the ends;
        exact node values where R hits a node): vals ↦ K vals with K of rows summing to 1,
        cached for point sets of up to :data:`CACHE_POINTS` (probes and periphery grids recur
        from solve to solve)."""
        R = np.ascontiguousarray(R, dtype=float)
        if R.size <= CACHE_POINTS:
            K = _barycentric(self.a, self.b, self.N, R.tobytes())
        else:
            K = _barycentric_matrix(self.a, self.b, self.N, R)
        return (K @ vals).T


CACHE_POINTS = 4096


@functools.lru_cache(maxsize=256)
def _barycentric(a, b, N, key):
    K = _barycentric_matrix(a, b, N, np.frombuffer(key, dtype=float))
    K.flags.writeable = False
    return K


def _barycentric_matrix(a, b, N, R):
    """(len(R), N+1) interpolation matrix of the Lobatto points of [a, b] (rows sum to 1)."""
    x = np.clip(2.0 * (R - a) / (b - a) - 1.0, -1.0, 1.0)
    xj, w = _lobatto_weights(N)
    K = np.subtract.outer(x, xj)
    hit = K == 0.0
    exact = hit.any()
    if exact:
        K[hit] = 1.0
    np.divide(w, K, out=K)
    K /= K.sum(axis=1, keepdims=True)
    if exact:
        rows, cols = np.nonzero(hit)
        K[rows] = 0.0
        K[rows, cols] = 1.0
    return K


@functools.lru_cache(maxsize=64)
def _lobatto_weights(N):
    """Lobatto points (ascending, as :func:`cheb`) and their barycentric weights."""
    x = cheb(N)[0]
    w = (-1.0) ** np.arange(N + 1)
    w[[0, -1]] *= 0.5
    return x, w



class _Geometry:
    """The scene-independent arrays of a piece set at one N, stacked (m pieces × n nodes)."""

    def __init__(self, pcs, N):
        self.P = [_Piece(a, b, Lp, N) for (a, b, Lp) in pcs]
        n = N + 1
        self.D = np.array([pc.D for pc in self.P])                       # (m, n, n)
        self.Et = np.array([pc.Et for pc in self.P])                     # ∂et/∂u
        self.invR = np.array([1.0 / pc.safeR for pc in self.P])          # (m, n)
        self.Dr = self.D + np.einsum("ki,ij->kij", 2.0 * self.invR, np.eye(n))   # Φ′ + 2Φ/R
        self.Lp = np.array([pc.Lp for pc in self.P])[:, None]
        self.diag = np.arange(n)
        for a in (self.D, self.Et, self.invR, self.Dr, self.Lp):
            a.flags.writeable = False


@functools.lru_cache(maxsize=128)
def _geometry(pcs, N):
    return _Geometry(pcs, N)


class SpectralSystem:
    """The collocation residual F(x) and its dense Jacobian for one scene and piece set, with
    the same N on every piece: the pieces are stacked (m pieces × n = N + 1 nodes), so each
    term is one batched array operation whatever the number of pieces. x holds per piece
    its u then its p: x.reshape(m, 2, n)."""

    def __init__(self, scene, pcs, Ns):
        Ns = [int(v) for v in (Ns if np.ndim(Ns) else [Ns] * len(pcs))]
        if len(set(Ns)) != 1:
            raise ValidationError(f"spectral: one N on every piece is required, got {Ns}")
        self.scene = scene
        g = _geometry(tuple(tuple(float(v) for v in pc) for pc in pcs), Ns[0])
        self.P, self.D, self.Et, self.invR, self.Dr, self.Lp = g.P, g.D, g.Et, g.invR, g.Dr, g.Lp
        self.m, self.n, self.centre, self._diag = len(g.P), Ns[0] + 1, g.P[0].centre, g.diag
        self.off = np.arange(self.m + 1) * (2 * self.n)
        self.N = int(self.off[-1])
        self.q = self.bf = 0.0
        if scene.forced:
            fo = scene.terms
            self.q = np.array([fo.q(pc.R, pc.Lp) * np.ones(self.n) for pc in self.P])
            self.bf = np.array([fo.b(pc.R) * np.ones(self.n) for pc in self.P])

    def split(self, x):
        X = x.reshape(self.m, 2, self.n)
        return [(X[k, 0], X[k, 1]) for k in range(self.m)]

    def _local(self, x):
        """Nodal (u, p, u′, p′, er, et, S_RR, S_ΘΘ, m̂, Ĵ, ĉ), each (m, n)."""
        s = self.scene
        X = x.reshape(self.m, 2, self.n)
        u, p = X[:, 0], X[:, 1]
        dX = np.matmul(self.D, X.transpose(0, 2, 1))                  # (m, n, 2)
        du, dp = dX[..., 0], dX[..., 1]
        et = u * self.invR
        if self.centre:
            et[0, 0] = du[0, 0]
        Srr, Stt = physics.stresses(du, et, s.lam, s.mu, s.kinematics)
        mh, J, c = physics.fluid_coefficients(du, et, s.kinematics)
        return u, p, du, dp, et, Srr, Stt, mh, J, c

    def residual(self, x):
        s = self.scene
        u, p, du, dp, et, Srr, Stt, mh, J, c = self._local(x)
        Phi = mh * dp
        F = np.empty((self.m, 2, self.n))
        F[:, 0] = np.matmul(self.D, Srr[..., None])[..., 0] + 2.0 * (Srr - Stt) * self.invR - c * dp + self.bf
        F[:, 1] = np.matmul(self.D, Phi[..., None])[..., 0] + 2.0 * Phi * self.invR + J * self.Lp * (s.Y - p) + self.q
        F[0, 0, 0] = u[0, 0]                                 # R = 0: u = 0, p′ = 0
        F[0, 1, 0] = dp[0, 0]
        F[1:, 0, 0] = Srr[:-1, -1] - Srr[1:, 0]              # junctions: traction and flux (right piece's first row)
        F[1:, 1, 0] = Phi[:-1, -1] - Phi[1:, 0]
        F[:-1, 0, -1] = u[:-1, -1] - u[1:, 0]                # continuity of u and p (left piece's last row)
        F[:-1, 1, -1] = p[:-1, -1] - p[1:, 0]
        F[-1, 0, -1] = u[-1, -1] - s.terms.u_outer
        G, pout = s.gamma, s.terms.p_outer
        if math.isinf(G):
            F[-1, 1, -1] = p[-1, -1] - pout
        else:
            F[-1, 1, -1] = (Phi[-1, -1] + c[-1, -1] * G * (p[-1, -1] - pout)) / (1.0 + G)
        return F.reshape(-1)

    def jacobian(self, x):
        s = self.scene
        m, n = self.m, self.n
        u, p, du, dp, et, Srr, Stt, mh, J, c = self._local(x)
        D, Et = self.D, self.Et
        a_r, a_t, b_r, b_t = physics.stress_derivatives(du, et, s.lam, s.mu, s.kinematics)
        (m_r, m_t), (J_r, J_t), (c_r, c_t) = physics.fluid_derivatives(du, et, s.kinematics)
        g = lambda v: np.asarray(v)[..., None]
        dSrr = g(a_r) * D + g(a_t) * Et
        dStt = g(b_r) * D + g(b_t) * Et
        dc = g(c_r) * D + g(c_t) * Et
        dPhi_u = g(dp) * (g(m_r) * D + g(m_t) * Et)
        dPhi_p = g(mh) * D
        dJ = g(J_r) * D + g(J_t) * Et
        blk = np.empty((m, 2, n, 2, n))
        blk[:, 0, :, 0] = np.matmul(D, dSrr) + 2.0 * g(self.invR) * (dSrr - dStt) - g(dp) * dc
        blk[:, 0, :, 1] = -g(c) * D
        blk[:, 1, :, 0] = np.matmul(self.Dr, dPhi_u) + g(self.Lp * (s.Y - p)) * dJ
        blk[:, 1, :, 1] = np.matmul(self.Dr, dPhi_p)
        blk[:, 1, self._diag, 1, self._diag] -= J * self.Lp
        # the condition rows (module docstring): zero them, then set the entries
        blk[:, :, 0] = 0.0
        blk[:, :, -1] = 0.0
        A = np.zeros((m, 2 * n, m, 2 * n))
        k = np.arange(m)
        A[k, :, k, :] = blk.reshape(m, 2 * n, 2 * n)
        A = A.reshape(self.N, self.N)
        o = self.off
        A[0, 0] = 1.0                                        # piece 0, R = 0
        A[n, n:2 * n] = D[0, 0]
        for j in range(1, m):                                # junction rows of piece j (first node)
            um, pm, us, ps = o[j - 1], o[j - 1] + n, o[j], o[j] + n
            A[us, um:um + n] = dSrr[j - 1, -1]
            A[us, us:us + n] = -dSrr[j, 0]
            A[ps, um:um + n] = dPhi_u[j - 1, -1]
            A[ps, pm:pm + n] = dPhi_p[j - 1, -1]
            A[ps, us:us + n] = -dPhi_u[j, 0]
            A[ps, ps:ps + n] = -dPhi_p[j, 0]
        for j in range(m - 1):                               # continuity rows of piece j (last node)
            iuN, ipN = o[j] + n - 1, o[j] + 2 * n - 1
            A[iuN, iuN], A[iuN, o[j + 1]] = 1.0, -1.0
            A[ipN, ipN], A[ipN, o[j + 1] + n] = 1.0, -1.0
        us, ps = o[m - 1], o[m - 1] + n
        iuN, ipN = us + n - 1, ps + n - 1
        A[iuN, iuN] = 1.0
        G = s.gamma
        if math.isinf(G):
            A[ipN, ipN] = 1.0
        else:
            pout = s.terms.p_outer
            A[ipN, us:us + n] = (dPhi_u[-1, -1] + G * (p[-1, -1] - pout) * dc[-1, -1]) / (1.0 + G)
            A[ipN, ps:ps + n] = dPhi_p[-1, -1] / (1.0 + G)
            A[ipN, ipN] += c[-1, -1] * G / (1.0 + G)
        return A

    def admissible(self, x):
        """f′ > 0 and f/R > 0 at every node (finite strain)."""
        if self.scene.kinematics == "small":
            return True
        X = x.reshape(self.m, 2, self.n)
        et = X[:, 0] * self.invR
        if self.centre:
            et[0, 0] = 0.0
        return not (np.any(np.matmul(self.D, X[:, 0, :, None]) <= -1.0) or np.any(et <= -1.0))

    def pack(self, fn):
        """State vector from a function R -> (u, p), called once on every piece's nodes."""
        R = np.array([pc.R for pc in self.P])
        u, p = fn(R.ravel())
        return np.stack([np.reshape(u, R.shape), np.reshape(p, R.shape)], axis=1).reshape(-1)

    def nodal(self, x):
        """(m, n, 4): u, u′, p, p′ at the nodes of each piece."""
        X = x.reshape(self.m, 2, self.n).transpose(0, 2, 1)
        dX = np.matmul(self.D, X)
        return np.stack([X[..., 0], dX[..., 0], X[..., 1], dX[..., 1]], axis=-1)

    def coefficients(self, x):
        """Chebyshev coefficients per piece, (N+1, 4) for (u, u′, p, p′)."""
        C = np.matmul(_dct_matrix(self.n - 1), self.nodal(x))
        return list(C)

    def evaluator(self, x):
        """R -> {u, du, p, dp}: the piecewise interpolants (du = D u, dp = D p at the nodes)."""
        vals = list(self.nodal(x))
        edges = np.array([pc.b for pc in self.P[:-1]])

        def interp(R):
            R = np.asarray(R, dtype=float)
            flat = R.ravel()
            lo = hi = 0
            if flat.size and edges.size:
                lo, hi = np.searchsorted(edges, (flat.min(), flat.max()), side="left")
            if lo == hi:                                     # every point on one piece
                out = self.P[int(lo)].evaluate(vals[int(lo)], flat)
            else:
                idx = np.searchsorted(edges, flat, side="left")
                out = np.empty((4, flat.size))
                for k in range(int(lo), int(hi) + 1):
                    sel = idx == k
                    if sel.any():
                        out[:, sel] = self.P[k].evaluate(vals[k], flat[sel])
            return {"u": out[0].reshape(R.shape), "du": out[1].reshape(R.shape),
                    "p": out[2].reshape(R.shape), "dp": out[3].reshape(R.shape)}
        return interp

    def tail(self, coef, frac=1.0 / 6.0):
        """Relative envelope of the trailing coefficients, per field (the plateau rule)."""
        scale = self._scales(coef)
        est = {}
        for name, i in (("u", 0), ("p", 2)):
            worst = 0.0
            for c in coef:
                a = np.abs(c[:, i])
                k = max(3, int(math.ceil(frac * a.size)))
                worst = max(worst, float(a[-k:].max()))
            est[name] = worst
            est[name + "_rel"] = worst / scale[name]
        return est

    @staticmethod
    def _scales(coef):
        """Field scales (norms.field_scale) bounded from the coefficients: Σ|c_k| ≥ max|f|."""
        p = max(float(np.abs(c[:, 2]).sum()) for c in coef)
        u = max(float(np.abs(c[:, 0]).sum()) for c in coef)
        return {"p": max(p, 1e-300), "u": max(u, SCALE_FLOOR * p, 1e-300)}

    def decay(self, coef):
        """Geometric decay of the Chebyshev coefficients of u and p: on each piece the envelope
        e_k = max_{j≥k} |c_j| / scale is fitted by log e_k = a + k log ρ over its upper two
        thirds above the rounding level (≥ 4 points). Returns (ρ, tail, resolved): the slowest
        ρ, the largest fitted e_N, and whether every tail is at rounding level (nothing to fit)."""
        scale = self._scales(coef)
        rho, tail, fitted = 0.0, 0.0, False
        N = coef[0].shape[0] - 1
        if all(c.shape[0] == N + 1 for c in coef):          # one N on every piece: all at once
            blocks = [np.abs(np.column_stack([c[:, 0] / scale["u"], c[:, 2] / scale["p"]])) for c in coef]
            groups = [(N, np.hstack(blocks))]
        else:
            groups = [(c.shape[0] - 1, np.abs(np.column_stack([c[:, 0] / scale["u"], c[:, 2] / scale["p"]])))
                      for c in coef]
        for n, A in groups:
            env = np.maximum.accumulate(A[::-1], axis=0)[::-1]          # (n+1, fields)
            k = np.arange(n // 3, n + 1, dtype=float)
            E = env[n // 3:]
            ok = E > 10.0 * np.finfo(float).eps * n
            cnt = ok.sum(axis=0)
            fit = cnt >= 4
            if not fit.any():
                continue
            # least-squares lines log E = a + k log ρ over each column's points above rounding
            w = ok[:, fit].astype(float)
            y = np.log(np.where(ok[:, fit], E[:, fit], 1.0))
            sw = w.sum(axis=0)
            km = (w * k[:, None]).sum(axis=0) / sw
            ym = (w * y).sum(axis=0) / sw
            dk = (k[:, None] - km) * w
            slope = (dk * (y - ym)).sum(axis=0) / (dk * dk).sum(axis=0)
            icpt = ym - slope * km
            slope = np.minimum(slope, 0.0)
            rho = max(rho, float(np.exp(slope).max()))
            tail = max(tail, float(np.exp(icpt + slope * n).max()))
            fitted = True
        return rho, tail, not fitted


class SpectralBackend(Backend):
    """Piecewise Chebyshev collocation: exponential convergence, the accuracy anchor."""
    name = "spectral"
    serves = frozenset({("finite", "steady"), ("small", "steady")})
    orders = {}                  # no algebraic order: convergence is exponential in N
    convergence = "exponential"
    default_n = 32
    tol_n = 12
    options = {"xtol": "Newton step tolerance", "ftol": "Newton backward-error tolerance",
               "maxiter": "Newton iteration cap", "n0": "--tol: the first N",
               "start": "--tol: a nearby answer (any Solution) to start the first Newton from"}
    refinement = [4, 6, 8, 10, 12, 14, 16, 20, 24]
    tolerances = [1e-4, 1e-6, 1e-8, 1e-10, 1e-12]
    fixed = [6, 8, 10, 12, 16, 20]

    def _solve(self, scene, n, level=0, guess=None, **newton_opts):
        N = int(n) * 2 ** int(level)
        if N < 2:
            raise ValidationError(f"spectral needs n >= 2 points per piece, got {N}")
        return self._solve_points(scene, N, guess=guess, **newton_opts)

    def _solve_points(self, scene, N, guess=None, **newton_opts):
        t0 = time.perf_counter()
        pcs = pieces(scene)
        make = lambda sc: SpectralSystem(sc, pcs, [N] * len(pcs))
        first = make(scene)
        warm = None
        if guess is not None:
            warm = first.pack(lambda R: (lambda g: (g["u"], g["p"]))(guess.eval(R)))
        t1 = time.perf_counter()
        sysm, res, info = solve_nonlinear(scene, lambda sc: first if sc is scene else make(sc),
                                          lambda st: np.zeros(st.N), warm=warm, **newton_opts)
        t2 = time.perf_counter()
        R = np.concatenate([pc.R if k == 0 else pc.R[1:] for k, pc in enumerate(sysm.P)])
        parts = sysm.split(res.x)
        u = np.concatenate([pr[0] if k == 0 else pr[0][1:] for k, pr in enumerate(parts)])
        p = np.concatenate([pr[1] if k == 0 else pr[1][1:] for k, pr in enumerate(parts)])
        coef = sysm.coefficients(res.x)
        tail = sysm.tail(coef)
        t3 = time.perf_counter()
        sol = Solution(scene=scene, backend=self.name, R=R, u=u, p=p, interpolant=sysm.evaluator(res.x),
                        message="Newton converged", iterations=res.iterations, backward_error=res.residual,
                        resolution={"points_per_piece": N, "pieces": len(pcs), "n": N, "nodes": int(R.size)},
                        setup_time=(t1 - t0) + (t3 - t2), solve_time=t2 - t1,
                        diagnostics={"newton_step": res.step, "continuation": info["continuation"],
                                     "unknowns": int(sysm.N), "coefficient_tail": tail,
                                     "piece_edges": [pc[0] for pc in pcs] + [1.0]})
        sol._system, sol._x, sol._coef, sol._lu = sysm, res.x, coef, res.lu
        return sol

    @staticmethod
    def rounding(sol, P):
        """Per-quantity rounding noise of a converged answer: the change one more Newton
        correction δ = −J⁻¹F(x) makes (at convergence F is rounding, and J⁻¹ carries it into
        the solution with the conditioning of the collocation system, which grows like N⁴;
        for a near-zero field measured against the floored scale this exceeds 2·eps·N²).
        J is Newton's last factorisation (within one converged step of x). Fields are
        compared on P; a periphery maximum moves by at most the largest change of its field
        (|max f − max g| ≤ max|f − g|)."""
        from dataclasses import replace
        from edema_verify.newton import _factor
        from edema_verify.norms import max_abs
        from edema_verify.quantities import AT_KEYS, PERIPHERY, steady_quantities
        sysm, x = sol._system, sol._x
        try:
            lu = sol._lu if getattr(sol, "_lu", None) is not None else _factor(sysm.jacobian(x), 0)
            dx = -lu.solve(sysm.residual(x))
        except (ValueError, np.linalg.LinAlgError, ConvergenceError):
            return {}
        q = steady_quantities(sol, P)
        other = replace(sol, interpolant=sysm.evaluator(x + dx))
        F = other.fields(P)
        out = {k: max_abs(q.fields[k], F[k]) / q.scales[k] for k in AT_KEYS}
        out.update({k: max_abs(q.fields[f], F[f]) / q.scales[k] for k, f in PERIPHERY.items()})
        out["outflow"] = abs(q.scalars["outflow"] - other.outflow()) / q.scales["outflow"]
        return out

    def _solve_tol(self, scene, tol, n0=None, times=None, start=None, **newton_opts):
        """N from the coefficient decay, the error from two solves.

        A coarse solve (N₀ = ``n0``, default 12) gives the geometric decay ρ of its Chebyshev
        coefficients (:meth:`SpectralSystem.decay`) and the N predicted to certify tol; one
        solve there, warm-started, follows. The change c_k from N₀ to N in each reported
        quantity k is the error of N₀ (to within the ratio below); the error of N is
        SAFETY · c_k r_k/(1 − r_k), r_k = (t_N/t_{N₀}) (N/N₀)^κ with t the fitted coefficient
        tails (errors fall like the tails times N^κ, the collocation error's own growth with
        N: κ = 1.5 for u, f, u/R and its maximum, 2 for the rest; fig3 measured ≤ 1.3 and
        1.6–2.4). Rounding floors every estimate (2 eps N², and near the rounding level ROUNDING_SAFETY × the change
        one more Newton correction makes). If the estimate misses tol, N grows from the finer
        solve's decay; if the changes stop shrinking (rounding plateau) or N passes N_MAX, the
        solve fails loudly. Two answers at rounding level (no coefficient above rounding, e.g.
        p ≡ Ȳ, u ≡ 0 at Γ̄ = 0) are certified by their change."""
        from edema_verify.quantities import estimate_record, probe, relative_differences, steady_quantities, worst
        t_start = time.perf_counter()
        N = int(n0 or self.tol_n)
        sols, history = [], []
        setup = 0.0
        eps = np.finfo(float).eps
        while True:
            prev = sols[-1] if sols else None
            try:
                sol = self._solve_points(scene, N, guess=prev if prev is not None else start, **newton_opts)
            except ConvergenceError:
                # an under-resolved polynomial can have no nearby discrete solution: refine
                # (cold start) until one converges, then carry on from there
                if prev is not None or N >= N_MAX or len(history) >= 3:
                    raise
                history.append((N, math.inf))
                N = int(math.ceil(1.5 * N / 2.0) * 2)
                continue
            setup += sol.setup_time
            sols.append(sol)
            rho, tail, resolved = sol._decay = sol._system.decay(sol._coef)
            noise = 2.0 * eps * N * N
            est, ratio = None, None
            if prev is not None:
                P = probe(sol)
                change = relative_differences(steady_quantities(prev, P), steady_quantities(sol, P))
                history.append((N, worst(change)))
                Nc = prev.resolution["points_per_piece"]
                tail_c = prev._decay[1]
                grow = N / Nc
                r = {k: (tail / tail_c) * grow ** (1.5 if k in DISPLACEMENT_VALUES else 2.0) if tail_c > 0
                     else math.inf for k in change}
                ratio = worst(change) / (tail_c * Nc * Nc) if tail_c > 0 else None
                if resolved and prev._decay[2]:
                    # both answers at rounding level: their change is rounding, and bounds it
                    est = {k: SAFETY * max(v, noise) for k, v in change.items()}
                elif max(r.values()) <= 0.5:
                    est = {k: max(SAFETY * v * r[k] / (1.0 - r[k]), noise) for k, v in change.items()}
                if est is not None and worst(est) <= tol:
                    if tol < 1e3 * eps * N ** 3 or resolved:                 # near the rounding level: measure it
                        rnd = self.rounding(sol, P)
                        est = {k: max(v, ROUNDING_SAFETY * rnd.get(k, 0.0)) for k, v in est.items()}
                    if worst(est) <= tol:
                        sol.error_estimate = estimate_record(
                            est, "geometric remainder of the change from the coarser N (decay fitted to the "
                                 "Chebyshev coefficients)" if not resolved else "rounding level (no coefficient "
                                 "above rounding)", decay=rho, tail_ratio=max(r.values()), coarse_n=Nc)
                        sol.setup_time, sol.solve_time = setup, time.perf_counter() - t_start - setup
                        sol.diagnostics["resolution_history"] = history
                        return sol
                if len(history) >= 3 and worst(change) > 0.25 * history[-2][1]:
                    raise ConvergenceError(f"spectral: tolerance {tol:g} not reached: the solution stopped "
                                           "improving (rounding plateau); (N, change): "
                                           + ", ".join(f"({n}, {c:.1e})" for n, c in history))
            if N >= N_MAX:
                raise ConvergenceError(f"spectral: tolerance {tol:g} not reached: N reached {N_MAX}; (N, change): "
                                       + ", ".join(f"({n}, {c:.1e})" for n, c in history))
            N = min(N_MAX, self._next_n(N, rho, tail, tol, resolved, ratio))

    @staticmethod
    def _next_n(N, rho, tail, tol, resolved, ratio=None):
        """The N predicted to certify tol: the estimate is about SAFETY · ratio · t_N · N² with
        t_N the coefficient tail (ρ^{N−N₀} t_{N₀}) and ratio = error ÷ (t N²), measured on the
        last pair of solves or taken as 1/4 (fig3: 1/6.5 … 1/8); aimed at tol / MARGIN, at least
        N + 4 and at most 3N, even; ×1.5 while the decay is not geometric."""
        if resolved:
            nxt = N + 4
        elif 0.0 < rho < 0.9 and tail > 0.0:
            c = SAFETY * (0.25 if ratio is None else ratio)
            nxt = float(N)
            for _ in range(4):                     # N appears on both sides: a few fixed-point passes
                nxt = N + math.log(tol / (MARGIN * c * tail * nxt * nxt)) / math.log(rho)
            nxt = min(max(nxt, N + 4), 3.0 * N)
        else:
            nxt = 1.5 * N
        return int(math.ceil(nxt / 2.0) * 2)
