"""Exact steady small-strain reference for one off-centre spherical lesion in the unit ball.

Problem (dimensionless, MODEL.md §2 in three dimensions). B = {|x| < 1}; lesion
L = {|x − c| < a}, c = (0, 0, d), |d| + a < 1; Lp = Lp_in in L, Lp_out in B \\ L:

    −∇²p = Lp (Y − p),   p and ∂p/∂n continuous on ∂L,   −∂p/∂r = Γ p on r = 1 (Γ = ∞: p = 0)
    M ∇(∇·u) − μ ∇×∇×u = ∇p,   u = 0 on r = 1            (M = λ + 2μ)

Construction (axisymmetric; (ρ, z) meridian coordinates; k = √Lp; κ = k × the
radius of the sphere a series is normalised on):

* pressure: p = Y(1 − i₀(k|x−c|)/i₀(ka)) + Σ A_n i_n(k ρ′)/i_n(ka) P_n(cos θ′) in L, and
  p = Y(1 − i₀(kr)/i₀(k)) + Σ C_n i_n(kr)/i_n(k) P_n(cos θ) + Σ B_n k_n(kρ′)/k_n(ka) P_n(cos θ′)
  outside (primes: about the lesion centre). The particular parts are O(Lp Y) for small
  Lp, so no coefficient carries the cancellation p = Y + (−Y + small).
  Continuity of p, ∂p/∂ρ′ on ρ′ = a and the Robin condition on r = 1, projected on
  P_m by Gauss–Legendre quadrature on each sphere, give one square system for
  (A, B, C). The projection of a basis function centred on one sphere onto the
  Legendre modes of the other is the translation (addition-theorem) matrix; it is
  computed by quadrature rather than from Gaunt-coefficient sums, which cancel badly
  for large k·d (tests check it against the Gegenbauer addition theorem).
* displacement: u = ∇φ + u_h. M∇²φ = p per region with particular solutions whose
  harmonic part is removed, (f − f|_{k=0})/κ², so they stay O(1) as k → 0 and reduce to
  r² h_n/(4n + 6) (regular) and ρ² h_{−n−1}/(2 − 4n) (singular) at k = 0. Harmonic
  corrections α_n (ρ′/a)ⁿPₙ inside and β_n (a/ρ′)ⁿ⁺¹Pₙ outside make ∇φ continuous on ∂L;
  then ∇²φ = p/M is continuous too, so φ is C² and u, the strain and the traction are
  continuous. u_h = Σ a_n ∇(rⁿPₙ) + b_n [A_n r²∇(rⁿPₙ) + B_n x rⁿPₙ] (homogeneous Navier,
  A_n = 2μ + (n + 3)(λ + μ), B_n = −(μ(4n + 2) + 2n(λ + μ))) cancels ∇φ on r = 1.
* Bessel values are ratios: i_n by the backward continued-fraction recurrence of
  q_j = i_j/(x i_{j−1}), k_n by the forward recurrence of s_j = x k_j/k_{j−1}; regular
  terms are (radial factor) × (solid harmonic polynomial), so nothing is singular at
  the centres or on the axis, and derivatives are analytic.

Truncation: every series runs to degree N; N grows until the tail estimate (the
largest weighted coefficient of the last 4 degrees, divided by 1 − q with q the
observed geometric ratio) is below ``tol`` relative to max|p|, max|∇p|, max|u|,
max|∇u| over the ball. Otherwise :class:`~edema_verify.errors.ConvergenceError`.

Where it stops converging fast (measured, tol = 1e-12; Lp_in = 10, Lp_out = 0.1,
Γ = 1 unless stated; see tests/test_exact_offcentre.py for the code that measures):

    a = 0.2:  d + a = 0.4 → N = 20, 0.6 → 30, 0.8 → 60, 0.9 → 110, 0.95 → 210,
              0.97 → 330; 0.98 → ConvergenceError (degree cap 400).
    d + a = 0.7: a = 0.05 → N = 20, 0.2 → 40, 0.4 → 40, 0.6 → 70
    large k: Lp_out = 1e4, 1e6 (a = 0.2, d = 0.4) need N = 20–30, because the lesion
    and the boundary decouple like e^{−k(1 − d − a)}; with the lesion near the
    boundary and large k the degree grows like √(k a) (Lp_out = 1e4, d + a = 0.9: N = 150).
    Lp = 0 in either region: harmonic limit, no loss.

The degree needed grows like log(tol)/log(ϱ) with ϱ → 1 as the gap 1 − d − a → 0
(ϱ ≈ 1 − c·√gap), so the cap is reached near d + a ≈ 0.97 for a = 0.2.
Work is float64: every basis function is O(1) on its own sphere, the particular
parts avoid the Y-cancellation, and the measured interface/boundary residuals are
at 1e-14 – 1e-13 of the field scales.
"""
from __future__ import annotations

import functools
import math

import numpy as np
from scipy import special

from .errors import ConvergenceError, ValidationError
from .scene import _finite as _num          # a real number, not NaN (±inf allowed)

__all__ = ["ExactOffCentre"]

#: degree cap of the adaptive truncation
N_MAX = 400
_N_START = 16
#: relative rounding of an evaluation (measured up to 1.5e-15, p on r = 1 at Γ̄ = ∞, where the tail
#: said 2e-16): every estimate is at least this
ROUNDING = 1e-14
_WINDOW = 4


# --------------------------------------------------------------------------- special functions
def _q_ratios(x, jmax, extra=30):
    """q[j] = i_j(x)/(x i_{j−1}(x)), j = 1..jmax (row 0 unused), x ≥ 0 of any shape.

    Backward recurrence q_j = 1/(2j + 1 + x² q_{j+1}) (all terms positive: stable),
    started at j = jmax + extra from scipy's scaled I_ν ratio where x is large, else
    from the Amos-type estimate (its error is damped by ≥ 1e-30 over the extra steps)."""
    x = np.asarray(x, float)
    J = jmax + extra
    nu = J + 0.5
    x2 = x * x
    cur = 1.0 / (nu + np.sqrt(nu * nu + x2))
    big = x > 0.5 * J
    if np.any(big):
        xb = x[big]
        cur = cur.copy()
        cur[big] = special.ive(J + 0.5, xb) / (xb * special.ive(J - 0.5, xb))
    q = np.empty((jmax + 1,) + x.shape)
    q[0] = np.nan
    for j in range(J - 1, 0, -1):
        cur = 1.0 / (2 * j + 1 + x2 * cur)
        if j <= jmax:
            q[j] = cur
    return q


def _s_ratios(x, jmax):
    """s[j] = x k_j(x)/k_{j−1}(x), j = 0..jmax (s_0 = x, s_1 = 1 + x, s_{j+1} = 2j + 1 + x²/s_j)."""
    x = np.asarray(x, float)
    s = np.empty((jmax + 1,) + x.shape)
    s[0] = x
    if jmax >= 1:
        s[1] = 1.0 + x
    x2 = x * x
    for j in range(1, jmax):
        s[j + 1] = 2 * j + 1 + x2 / s[j]
    return s


def _h(x):
    """(1 − e^{−2x})/(2x) (1 at 0), so sinh(x)/x = e^x h(x)."""
    x = np.asarray(x, float)
    safe = np.where(x > 1e-8, x, 1.0)
    return np.where(x > 1e-8, -np.expm1(-2.0 * safe) / (2.0 * safe), 1.0 - x)


def _series(y, coef):
    """Σ_j coef[j] y^j (Horner)."""
    acc = np.zeros_like(y) + coef[-1]
    for c in coef[-2::-1]:
        acc = acc * y + c
    return acc


_G2_COEF = np.array([(-1.0) ** j / math.factorial(j + 2) for j in range(22)])
_P2_COEF = np.array([(-1.0) ** m * (m - 1) / math.factorial(m) for m in range(2, 26)])


def _G2(y):
    """(e^{−y} − 1 + y)/y²."""
    y = np.asarray(y, float)
    sm = np.abs(y) < 0.5
    ys = np.where(sm, y, 1.0)
    yl = np.where(sm, 1.0, y)
    return np.where(sm, _series(ys, _G2_COEF), (np.expm1(-yl) + yl) / (yl * yl))


def _P2y2(y):
    """(1 − e^{−y}(1 + y))/y²."""
    y = np.asarray(y, float)
    sm = np.abs(y) < 0.5
    ys = np.where(sm, y, 1.0)
    yl = np.where(sm, 1.0, y)
    return np.where(sm, _series(ys, _P2_COEF), -(np.expm1(-yl) + yl * np.exp(-yl)) / (yl * yl))


_REG_SERIES = 1.5      # κ at or below which (ε_n − 1)/κ² is summed as a series
_NSER = 16


def _regular(kappa, rt, nmax):
    """Regular radial factors about a centre, normalised on the sphere r̃ = 1 (r̃ ≤ 1).

    ε_n(r̃) = E_n(κr̃)/E_n(κ), E_n(x) = i_n(x)/xⁿ, for n = 0..nmax+2, so that
    ε_n(r̃)·S_n(x̃) = i_n(κr̃)/i_n(κ)·Pₙ with S_n = r̃ⁿPₙ; ∇̃ε_n = c_n ε_{n+1} x̃, c_n = κ² q_{n+1}(κ).
    ẽ_n = (ε_n − 1)/κ² (→ (r̃² − 1)/(2(2n + 3)) at κ = 0), ∇̃ẽ_n = et1_n x̃, ∇̃et1_n = et2_n x̃;
    for κ ≤ 1 the n = 0 gradient is that of ẽ₀ − r̃²/6 (ẽ₀'s own value is never used: S₀ = 1).
    Arrays are (n, point)."""
    rt = np.asarray(rt, float)
    X = kappa * rt
    qX = _q_ratios(X, nmax + 3)
    qK = _q_ratios(np.array([float(kappa)]), nmax + 3)[:, 0]
    eps = np.empty((nmax + 3,) + rt.shape)
    eps[0] = np.exp(kappa * (rt - 1.0)) * _h(X) / _h(kappa)
    for j in range(1, nmax + 3):
        eps[j] = eps[j - 1] * (qX[j] / qK[j])
    k2 = kappa * kappa
    c = k2 * qK[1:nmax + 4]
    col = (slice(None),) + (None,) * rt.ndim
    et1 = qK[1:nmax + 2][col] * eps[1:nmax + 2]
    if kappa <= 1.0:
        # n = 0: drop the constant's particular too (ẽ₀ − r̃²/6, same Laplacian up to a
        # constant): its gradient is then O(κ²), like the u a nearly uniform p drives
        et1[0] = -_psi_bracket(kappa, rt, eps[1], qK[1])
    et2 = (k2 * qK[1:nmax + 2] * qK[2:nmax + 3])[col] * eps[2:nmax + 3]
    if kappa > _REG_SERIES:
        et = (eps[:nmax + 1] - 1.0) / k2
    else:
        n = np.arange(nmax + 1)
        phi = np.ones((nmax + 1, _NSER + 1))
        for j in range(1, _NSER + 1):
            phi[:, j] = phi[:, j - 1] / (2 * j * (2 * n + 2 * j + 1))
        kp = k2 ** np.arange(_NSER + 1)
        F = np.einsum("nj,j->n", phi, kp)
        coef = phi[:, 1:] * kp[:-1]
        U = (rt * rt)[None] ** np.arange(1, _NSER + 1)[col]          # (j, points)
        et = (np.einsum("nj,j...->n...", coef, U) - coef.sum(axis=1)[col]) / F[col]
    return eps, c, et, et1, et2


def _psi_bracket(kappa, rt, eps1, q1):
    """1/3 − q₁(κ) ε₁(r̃) = (E₀(κ)/3 − E₁(κr̃))/E₀(κ) without cancellation at small κ."""
    if kappa > _REG_SERIES:
        return 1.0 / 3.0 - q1 * eps1
    j = np.arange(1, _NSER + 1)
    fa = np.array([1.0 / (3.0 * math.factorial(2 * i + 1)) for i in j])
    fb = np.array([(2 * i + 2) / math.factorial(2 * i + 3) for i in j])
    k2j = kappa ** (2 * j)
    u = rt * rt
    num = np.sum(k2j * fa) - _series(u, np.concatenate([[0.0], k2j * fb]))
    E0 = float(np.exp(kappa) * _h(kappa))
    return num / E0


_SING_RECUR = 1.0      # κ below which (R_n − h_n)/κ² comes from the recurrence


def _singular(kappa, rt, nmax):
    """Singular radial functions about the lesion centre, r̃ = ρ′/a ≥ 1.

    R_n = k_n(κr̃)/k_n(κ) with R′, R″; Rt_n = (R_n − r̃^{−n−1})/κ² (n ≥ 1) and
    Rt_0 = (R_0 − 1/r̃ + κ(1 − 1/r̃))/κ², so ∇̃²(Rt_n Pₙ) = R_n Pₙ and Rt stays O(1)
    as κ → 0 (limit (r̃^{1−n} − r̃^{−n−1})/(2 − 4n), and (r̃ − 1)²/(2r̃)); with Rt′, Rt″.
    Rt comes from the forward recurrence
    Rt_{n+1} = (R_{n−1} − h_{n+1})/(s_n s_{n+1}) + (2n + 1) Rt_n/(r̃ s_{n+1}) (s at κ)
    for κ < 1 and directly for κ ≥ 1. Arrays are (n, point)."""
    rt = np.asarray(rt, float)
    X = kappa * rt
    sX = _s_ratios(X, nmax + 1)
    sK = _s_ratios(np.array([float(kappa)]), nmax + 1)[:, 0]
    y = kappa * (rt - 1.0)
    n = np.arange(nmax + 1)[(slice(None),) + (None,) * rt.ndim]
    R = np.empty((nmax + 1,) + rt.shape)
    R[0] = np.exp(-y) / rt
    for j in range(1, nmax + 1):
        R[j] = R[j - 1] * sX[j] / (rt * sK[j])
    hn = rt[None] ** (-(n + 1.0))
    dR = R * (n - sX[1:nmax + 2]) / rt
    Rt = np.empty_like(R)
    dRt = np.empty_like(R)
    if kappa >= _SING_RECUR:
        k2 = kappa * kappa
        Rt[:] = (R - hn) / k2
        dRt[:] = (dR + (n + 1) * hn / rt) / k2
        Rt[0] += (1.0 - hn[0]) / kappa
        dRt[0] += hn[0] / (kappa * rt)
    else:
        ex = special.exprel(-y)
        Rt[0] = (rt - 1.0) ** 2 * _G2(y) / rt
        dRt[0] = ((rt - 1.0) * ex - Rt[0]) / rt
        if nmax >= 1:
            Rt[1] = hn[1] * (-(rt - 1.0) ** 2 * _P2y2(y) - (rt - 1.0) * ex) / (1.0 + kappa)
        for m in range(1, nmax):
            Rt[m + 1] = (R[m - 1] - hn[m + 1]) / (sK[m] * sK[m + 1]) + (2 * m + 1) * Rt[m] / (rt * sK[m + 1])
        if nmax >= 1:
            dRt[1:] = ((n[1:] - sX[2:nmax + 2]) * Rt[1:] - hn[1:] * rt * rt / sX[1:nmax + 1]) / rt
    d2Rt = R + n * (n + 1) * Rt / rt ** 2 - 2.0 * dRt / rt
    d2R = (kappa * kappa + n * (n + 1) / rt ** 2) * R - 2.0 * dR / rt
    return R, dR, d2R, Rt, dRt, d2Rt, hn


@functools.lru_cache(maxsize=16)
def _gauss_legendre(Q):
    """Gauss–Legendre nodes and weights on [−1, 1], polished by Newton steps on the
    three-term recurrence and made exactly symmetric (numpy's and scipy's rules are
    off by ~1e-12 in the Legendre Gram matrix at Q ≈ 200; these by ~1e-15·m)."""
    t = np.polynomial.legendre.leggauss(Q)[0]
    for _ in range(3):
        p0, p1 = np.ones_like(t), t.copy()
        for n in range(1, Q):
            p0, p1 = p1, ((2 * n + 1) * t * p1 - n * p0) / (n + 1)
        dp = Q * (t * p1 - p0) / (t * t - 1.0)
        if _ < 2:
            t = t - p1 / dp
    w = 2.0 / ((1.0 - t * t) * dp * dp)
    t = 0.5 * (t - t[::-1])
    w = 0.5 * (w + w[::-1])
    t.setflags(write=False)
    w.setflags(write=False)
    return t, w


def _legendre(t, nmax):
    """P_n(t), P_n′(t), P_n″(t) for n = 0..nmax, arrays (n, point)."""
    t = np.asarray(t, float)
    P = np.zeros((nmax + 1,) + t.shape)
    dP = np.zeros_like(P)
    d2P = np.zeros_like(P)
    P[0] = 1.0
    if nmax >= 1:
        P[1] = t
        dP[1] = 1.0
    for n in range(1, nmax):
        P[n + 1] = ((2 * n + 1) * t * P[n] - n * P[n - 1]) / (n + 1)
        dP[n + 1] = dP[n - 1] + (2 * n + 1) * P[n]
        d2P[n + 1] = d2P[n - 1] + (2 * n + 1) * dP[n]
    return P, dP, d2P


def _solid(rho, z, nmax):
    """Solid harmonics S_n = rⁿPₙ(z/r) and T_n = ∂_ρS_n/ρ with the shifted arrays
    n S_{n−1} (= ∂_z S_n), n(n−1) S_{n−2} (= ∂_zz S_n) and n T_{n−1} (= ∂_z T_n); (n, point)."""
    rho = np.asarray(rho, float)
    z = np.asarray(z, float)
    r2 = rho * rho + z * z
    S = np.zeros((nmax + 1,) + rho.shape)
    T = np.zeros_like(S)
    S[0] = 1.0
    if nmax >= 1:
        S[1] = z
    for n in range(1, nmax):
        S[n + 1] = ((2 * n + 1) * z * S[n] - n * r2 * S[n - 1]) / (n + 1)
        T[n + 1] = ((2 * n + 1) * z * T[n] - n * (2.0 * S[n - 1] + r2 * T[n - 1])) / (n + 1)
    n = np.arange(nmax + 1)[(slice(None),) + (None,) * rho.ndim]
    nS1 = np.zeros_like(S)
    nS1[1:] = n[1:] * S[:-1]
    nnS2 = np.zeros_like(S)
    nnS2[2:] = n[2:] * (n[2:] - 1) * S[:-2]
    nT1 = np.zeros_like(S)
    nT1[1:] = n[1:] * T[:-1]
    return S, T, nS1, nnS2, nT1


def _matmul(A, B):
    """A @ B without BLAS: the machine's threaded OpenBLAS is erratic for these sizes
    (a 200 × 200 LU measured 0.25 s with 2 threads, 0.3 ms with 1)."""
    return np.einsum("ij,jk->ik", A, B)


def _mv(A, x):
    return np.einsum("ij,j->i", A, x)


def _lu(A):
    """LU with partial pivoting (row-scaled A), numpy only; returns (LU, perm)."""
    A = A / np.max(np.abs(A), axis=1)[:, None]
    n = A.shape[0]
    perm = np.arange(n)
    for j in range(n - 1):
        i = j + int(np.argmax(np.abs(A[j:, j])))
        if A[i, j] == 0.0:
            raise np.linalg.LinAlgError("singular off-centre system")
        if i != j:
            A[[j, i]] = A[[i, j]]
            perm[[j, i]] = perm[[i, j]]
        A[j + 1:, j] /= A[j, j]
        A[j + 1:, j + 1:] -= np.multiply.outer(A[j + 1:, j], A[j, j + 1:])
    return A, perm


def _lu_solve(LU, perm, scale, b):
    x = (b / scale)[perm]
    n = x.size
    for j in range(n - 1):
        x[j + 1:] -= LU[j + 1:, j] * x[j]
    for j in range(n - 1, -1, -1):
        x[j] = (x[j] - np.sum(LU[j, j + 1:] * x[j + 1:])) / LU[j, j]
    return x


def _solve_refined(A, b):
    """x = A⁻¹b with one refinement step whose residual is formed in extended precision, so
    small unknowns next to O(1) ones (a nearly uniform p) keep their own relative accuracy."""
    scale = np.max(np.abs(A), axis=1)
    LU, perm = _lu(A)
    x = _lu_solve(LU, perm, scale, b)
    ld = np.longdouble
    res = (b.astype(ld) - np.sum(A.astype(ld) * x.astype(ld), axis=1)).astype(float)
    return x + _lu_solve(LU, perm, scale, res)


# --------------------------------------------------------------------------- field sums
def _reg_sum(rho, z, polys, e, e1, e2=None):
    """Σ_n e_n(r) S_n(ρ, z) with ∇e_n = e1_n x, ∇e1_n = e2_n x (scaled coordinates).

    Returns f, f_ρ, f_z and, with e2, f_ρρ, f_ρz, f_zz, f_ρ/ρ."""
    S, T, nS1, nnS2, nT1 = polys
    eT = np.sum(e * T, axis=0)
    e1S = np.sum(e1 * S, axis=0)
    f = np.sum(e * S, axis=0)
    hoop = eT + e1S
    fz = np.sum(e * nS1, axis=0) + z * e1S
    out = [f, rho * hoop, fz]
    if e2 is None:
        return out
    ennS2 = np.sum(e * nnS2, axis=0)
    e1T = np.sum(e1 * T, axis=0)
    e2S = np.sum(e2 * S, axis=0)
    enT1 = np.sum(e * nT1, axis=0)
    e1nS1 = np.sum(e1 * nS1, axis=0)
    frr = -eT - ennS2 + 2.0 * rho * rho * e1T + e1S + rho * rho * e2S
    frz = rho * (enT1 + e1nS1 + z * e1T + z * e2S)
    fzz = ennS2 + 2.0 * z * e1nS1 + e1S + z * z * e2S
    return out + [frr, frz, fzz, hoop]


def _sing_parts(r, t, s, RP, dRP, RdP, d2RP=None, dRdP=None, Rd2P=None):
    """f = Σ R_n(r) P_n(t) about a centre from the accumulated products (scaled coords):
    f, f_ρ, f_z and, with the second-order products, f_ρρ, f_ρz, f_zz, f_ρ/ρ."""
    g2 = RdP / r
    H = dRP - t * g2
    G = t * dRP + s * s * g2
    out = [RP, s * H, G]
    if d2RP is None:
        return out
    w = (dRdP - g2) / r
    Hr = d2RP - t * w
    Ht = dRdP - g2 - t * Rd2P / r
    Gr = t * d2RP + s * s * w
    Gt = dRP + t * dRdP - 2.0 * t * g2 + s * s * Rd2P / r
    frr = t * t * H / r + s * s * (Hr - t * Ht / r)
    frz = s * (-t * H / r + t * Hr + s * s * Ht / r)
    fzz = t * Gr + s * s * Gt / r
    return out + [frr, frz, fzz, H / r]


def _sing_sum(r, t, s, leg, R, dR, d2R=None):
    P, dP, d2P = leg
    acc = [np.sum(R * P, 0), np.sum(dR * P, 0), np.sum(R * dP, 0)]
    if d2R is not None:
        acc += [np.sum(d2R * P, 0), np.sum(dR * dP, 0), np.sum(R * d2P, 0)]
    return _sing_parts(r, t, s, *acc)


def _axis_frame(rho, z):
    """r, t = cos θ, s = sin θ about a centre (r > 0 assumed where used)."""
    r = np.hypot(rho, z)
    safe = np.where(r > 0, r, 1.0)
    return r, np.where(r > 0, z / safe, 1.0), np.where(r > 0, rho / safe, 0.0)


_KEYS = ("p", "dp_drho", "dp_dz", "u_rho", "u_z", "du_rho_drho", "du_rho_dz", "du_z_drho", "du_z_dz", "hoop")




class ExactOffCentre:
    """Exact steady small-strain (p, u) for one spherical lesion of radius ``a`` centred at
    (0, 0, ``d``) in the unit ball (module docstring); adaptive truncation to ``tol``.

    Attributes: ``degree`` (the larger of the two truncation degrees), ``degrees``
    ({"lesion": N_c, "origin": N_o}: the series about the lesion centre and about the
    origin are truncated separately), ``error_estimate``, ``scales``."""

    def __init__(self, a, d, Lp_in, Lp_out, Y=1.0, gamma=1.0, lam=0.5, mu=0.25, tol=1e-12):
        a, d = _num("a", a), _num("d", d)
        Lp_in, Lp_out = _num("Lp_in", Lp_in), _num("Lp_out", Lp_out)
        Y, gamma, lam, mu, tol = (_num(k, v) for k, v in
                                  (("Y", Y), ("gamma", gamma), ("lam", lam), ("mu", mu), ("tol", tol)))
        if not (0.0 < a < 1.0):
            raise ValidationError(f"lesion radius a must satisfy 0 < a < 1, got {a}")
        if not abs(d) + a < 1.0:
            raise ValidationError(f"the lesion must lie inside the ball: |d| + a < 1, got d = {d}, a = {a}")
        for name, v in (("Lp_in", Lp_in), ("Lp_out", Lp_out)):
            if not (v >= 0.0 and math.isfinite(v)):
                raise ValidationError(f"{name} must be finite and >= 0, got {v}")
        if not math.isfinite(Y):
            raise ValidationError(f"Y must be finite, got {Y}")
        if not gamma >= 0.0:
            raise ValidationError(f"gamma must be in [0, inf], got {gamma}")
        if not (math.isfinite(mu) and mu > 0.0):
            raise ValidationError(f"mu must be finite and > 0, got {mu}")
        if not (math.isfinite(lam) and lam + 2.0 * mu > 0.0):
            raise ValidationError(f"lam must be finite with lam + 2 mu > 0, got lam = {lam}")
        if not (tol > 0.0 and math.isfinite(tol)):
            raise ValidationError(f"tol must be finite and > 0, got {tol}")
        if gamma == 0.0 and Lp_in == 0.0 and Lp_out == 0.0:
            raise ValidationError("Lp = 0 everywhere with gamma = 0 leaves p undetermined")
        self.a, self.d, self.Lp_in, self.Lp_out = a, d, Lp_in, Lp_out
        self.Y, self.gamma, self.lam, self.mu, self.tol = Y, gamma, lam, mu, tol
        self.M = lam + 2.0 * mu
        self.k_in, self.k_out = math.sqrt(Lp_in), math.sqrt(Lp_out)
        self._kin = self.k_in * a          # lesion interior, regular about c, sphere a
        self._kB = self.k_out * a          # exterior, singular about c, sphere a
        self._kC = self.k_out              # exterior, regular about O, sphere 1
        # the constant part of p: Y(1 − i₀(kr)/i₀(kR)) per region (θ = 1; no cancellation when
        # p ≪ Y, i.e. Γ ≫ g) or Y itself (θ = 0; when p ≈ Y, Γ ≪ g). g = k coth k − 1 is the
        # radial p(1) = Y g/(g + Γ) with the volume-mean Lp.
        k_eff = math.sqrt(Lp_out * (1.0 - a ** 3) + Lp_in * a ** 3)
        g = k_eff / math.tanh(k_eff) - 1.0 if k_eff > 1e-4 else k_eff ** 2 / 3.0
        self._theta = 1 if gamma >= g else 0
        self._trivial = gamma == 0.0 or Y == 0.0
        if self._trivial:      # no outflow (or no drive): p ≡ Y, u ≡ 0 exactly
            self.Nc = self.No = self.degree = 0
            self.degrees = {"lesion": 0, "origin": 0}
            self._t, self._w = _gauss_legendre(8)
            self.scales = {"p": abs(Y), "grad_p": 0.0, "u": 0.0, "grad_u": 0.0}
            self.error_estimate = {"p": 0.0, "u": 0.0, "grad_p": 0.0, "grad_u": 0.0, "relative": 0.0,
                                   "degree": 0, "method": "exact: gamma = 0 or Y = 0 gives p = Y, u = 0"}
            self._history = []
        else:
            self._adapt()

    @classmethod
    def from_scene(cls, scene, tol=1e-12):
        """From a lesion scene (duck-typed: ``lesions[0].centre``, ``.radius``, ``.Lp``,
        ``Lp_tissue``, ``Y``, ``gamma``, ``lam``, ``mu``); the centre must lie on the z axis."""
        lesions = tuple(getattr(scene, "lesions", ()) or ())
        if len(lesions) != 1:
            raise ValidationError(f"ExactOffCentre needs exactly one lesion, got {len(lesions)}")
        if getattr(scene, "forcing", None) is not None:
            raise ValidationError("the off-centre reference is for unforced scenes only")
        L = lesions[0]
        radius = getattr(L, "radius", None)
        if radius is None:
            raise ValidationError("ExactOffCentre needs a spherical lesion (radius), not an ellipsoid")
        x, y, z = (float(v) for v in L.centre)
        if math.hypot(x, y) > 1e-14:
            raise ValidationError(f"the lesion centre must lie on the z axis, got {tuple(L.centre)}")
        return cls(a=radius, d=z, Lp_in=L.Lp, Lp_out=scene.Lp_tissue, Y=scene.Y, gamma=scene.gamma,
                   lam=scene.lam, mu=scene.mu, tol=tol)

    # ------------------------------------------------------------------ construction
    def _quadrature(self, N):
        """Gauss–Legendre rule in cos θ for projecting degree ≤ N: 2N + 64 nodes, more when the
        lesion centre is near the boundary (the spectrum of its series on r = 1 decays like |d|^m)."""
        extra = int(math.ceil(24.0 / math.log(1.0 / abs(self.d)))) if self.d != 0 else 0
        return _gauss_legendre(max(2 * N + 64, N // 2 + extra + 32))

    def _adapt(self):
        """Grow the two degrees (lesion series, origin series) until the tail estimate is ≤ tol."""
        deg = {"c": _N_START, "o": _N_START}
        history = []
        while True:
            self._solve(deg["c"], deg["o"])
            est = self._tail()
            history.append((deg["c"], deg["o"], est["relative"]))
            if est["relative"] <= self.tol:
                break
            grow = {}
            for g in ("c", "o"):
                e, q, floor = est["group"][g], est["group_ratio"][g], est["group_floor"][g]
                if e <= 0.5 * self.tol or floor or deg[g] >= N_MAX:
                    continue
                if 0.0 < q < 0.98:
                    need = deg[g] + math.log(0.5 * self.tol / e) / math.log(q) + _WINDOW
                    grow[g] = int(min(max(need, deg[g] + 8), 2 * deg[g], N_MAX))
                else:
                    grow[g] = min(2 * deg[g], N_MAX)
            if not grow:
                if all(deg[g] >= N_MAX or est["group"][g] <= 0.5 * self.tol or est["group_floor"][g]
                       for g in ("c", "o")) and not any(deg[g] >= N_MAX and not est["group_floor"][g]
                                                        and est["group"][g] > 0.5 * self.tol for g in ("c", "o")):
                    raise ConvergenceError(
                        f"off-centre series reached its rounding floor at degrees {deg['c']}/{deg['o']} "
                        f"(lesion/origin) with tail {est['relative']:.2e} > tol = {self.tol:.1e} "
                        f"(fields far below the scale of their parts, max|p| = {self.scales['p']:.3g}); "
                        f"ask for a larger tol")
                raise ConvergenceError(self._why(est["relative"], max(deg.values())))
            deg.update(grow)
        self.degrees = {"lesion": self.Nc, "origin": self.No}
        self.degree = max(self.Nc, self.No)
        fl = {k: max(est[k], ROUNDING) for k in ("p", "u", "grad_p", "grad_u")}
        self.error_estimate = {
            **fl, "relative": max(est["relative"], ROUNDING), "tail": est["relative"],
            "degree": self.degree, "degrees": dict(self.degrees),
            "method": (f"tail of the coefficients (last {_WINDOW} degrees of each series, extrapolated "
                       f"geometrically unless at the rounding floor) relative to max|p|, max|u| over the "
                       f"ball; grad_p, grad_u relative to max(max|grad f|, max|f|); at least the evaluation's "
                       f"rounding, {ROUNDING:g}")}
        self._history = history

    def _why(self, tail, N):
        gap = 1.0 - abs(self.d) - self.a
        kmax = max(self.k_in, self.k_out)
        if gap < 0.05:
            cause = f"lesion nearly touches the boundary (gap 1 - |d| - a = {gap:.3g})"
        elif kmax * max(self.a, gap) > 100:
            cause = f"extreme k (k_in = {self.k_in:.3g}, k_out = {self.k_out:.3g})"
        else:
            cause = f"slow series convergence (gap {gap:.3g}, a = {self.a:.3g})"
        return f"off-centre series did not reach tol = {self.tol:.1e} by degree {N}: tail {tail:.2e}; {cause}"

    def _solve(self, Nc, No):
        """Pressure coefficients A (inside, about c), B (outside, about c), C (outside, about O)."""
        a, d, Y = self.a, self.d, self.Y
        self.Nc, self.No = Nc, No
        t, w = self._quadrature(max(Nc, No))
        self._t, self._w = t, w
        s = np.sqrt(1.0 - t * t)
        Nm = max(Nc, No)
        m = np.arange(Nm + 1)
        Pm = _legendre(t, Nm)
        proj = ((2 * m + 1) / 2.0)[:, None] * w[None, :] * Pm[0]                 # (m, q)
        with np.errstate(divide="ignore", invalid="ignore"):
            projt = np.where(m[:, None] > 0, ((2 * m + 1) / (2.0 * m * (m + 1)))[:, None], 0.0) \
                * w[None, :] * (-s[None, :] * Pm[1])
        self._proj, self._projt = proj, projt
        mc, mo = m[:Nc + 1], m[:No + 1]

        # lesion sphere: the origin series (value, normal derivative) and the Y part outside
        rho_L, z_L = a * s, d + a * t
        rL = np.hypot(rho_L, z_L)
        eps, c, et, _, _ = _regular(self._kC, rL, No)
        S, T, nS1, _, _ = _solid(rho_L, z_L, No)
        f = eps[:No + 1] * S
        ce1 = c[:No + 1, None] * eps[1:No + 2]
        fn = s * rho_L * (eps[:No + 1] * T + ce1 * S) + t * (eps[:No + 1] * nS1 + ce1 * z_L * S)
        VC, DC = _matmul(proj[:Nc + 1], f.T), _matmul(proj[:Nc + 1], fn.T)          # (m ≤ Nc, n ≤ No)
        # ε₀ = 1 + κ²ẽ₀: the constant projects exactly, so a nearly uniform p (small Lp) puts
        # no O(eps·p) rounding into the m ≥ 1 rows
        vc0 = self._kC ** 2 * _mv(proj[:Nc + 1], et[0])
        VC[:, 0] = vc0
        VC[0, 0] += 1.0
        piv = -Y * self._kC ** 2 * _mv(proj[:Nc + 1], et[0])
        pid = -Y * _mv(proj[:Nc + 1], c[0] * eps[1] * (rho_L * s + z_L * t))

        # outer sphere: the lesion's singular series (value, radial derivative)
        rp, tp, sp = _axis_frame(s, t - d)
        R, dR, _, _, _, _, _ = _singular(self._kB, rp / a, Nc)
        Pp = _legendre(tp, Nc)
        fB, fB_rho, fB_z = _sing_parts(rp / a, tp, sp, R * Pp[0], dR * Pp[0], R * Pp[1])
        VB = _matmul(proj[:No + 1], fB.T)
        DB = _matmul(proj[:No + 1], ((s * fB_rho + t * fB_z) / a).T)               # (m ≤ No, n ≤ Nc)
        qin = _q_ratios(np.array([self._kin]), Nc + 2)[:, 0]
        cin = self._kin ** 2 * qin[1:Nc + 2]
        sB = _s_ratios(np.array([self._kB]), Nc + 1)[:, 0]
        lam_m = (mc + cin) / a
        mu_m = (mc - sB[1:Nc + 2]) / a
        qC = _q_ratios(np.array([self._kC]), No + 2)[:, 0]
        cC = self._kC ** 2 * qC[1:No + 2]
        if math.isinf(self.gamma):
            aR, bR = 1.0, 0.0
        else:
            aR, bR = self.gamma / (1.0 + self.gamma), 1.0 / (1.0 + self.gamma)

        # per mode m on ρ′ = a:  A − B − VC·C = rv,  λA − μB − DC·C = rd;  per mode on r = 1:
        # W·B + diag(aR + bR(m + c))·C = rr.  A and B are eliminated (λ − μ = (c_in + s_{m+1})/a > 0)
        rv = piv * self._theta
        rd = pid * self._theta
        rd[0] += self._theta * Y * cin[0] / a
        rr = np.zeros(No + 1)
        rr[0] = bR * Y * cC[0] if self._theta else -aR * Y
        lm = lam_m - mu_m
        g = (rd - lam_m * rv) / lm
        Km = (DC - lam_m[:, None] * VC) / lm[:, None]
        W = aR * VB + bR * DB
        Smat = _matmul(W, Km)
        Smat[mo, mo] += aR + bR * (mo + cC)
        self.C = _solve_refined(Smat, rr - _mv(W, g))
        self.B = g + _mv(Km, self.C)
        self.A = self.B + rv + _mv(VC, self.C)
        self._vc0, self._vc0row, self._piv0 = vc0[0], VC[0, 1:].copy(), piv[0]
        self._solve_u()

    def _mean_p(self):
        """≈ volume mean of p (Gauss quadrature about the lesion centre, 12 × 12 per region)."""
        t, w = _gauss_legendre(12)
        dt = -self.d * t + np.sqrt(self.d ** 2 * t * t + 1.0 - self.d ** 2)    # ρ′ to r = 1
        tot = 0.0
        for lo, hi, fn in ((np.zeros_like(t), np.full_like(t, self.a), self._fields_in),
                           (np.full_like(t, self.a), dt, self._fields_out)):
            rr = lo[:, None] + (hi - lo)[:, None] * (t[None, :] + 1.0) / 2.0
            ww = w[:, None] * w[None, :] * (hi - lo)[:, None] / 2.0 * rr ** 2
            rho, z = rr * np.sqrt(1.0 - t * t)[:, None], self.d + rr * t[:, None]
            p = fn(rho.ravel(), z.ravel(), corrections=False, uh=False)["p"].reshape(rr.shape)
            tot += np.sum(ww * p)
        return 2.0 * math.pi * tot / (4.0 * math.pi / 3.0)

    def _solve_u(self):
        """Harmonic corrections α, β on the lesion sphere, then u_h on r = 1."""
        a, d, Y, M, Nc, No = self.a, self.d, self.Y, self.M, self.Nc, self.No
        t = self._t
        s = np.sqrt(1.0 - t * t)
        mc, mo = np.arange(Nc + 1), np.arange(No + 1)
        self._kcomp = self._kcomp_out = 0.0
        self.alpha, self.beta = np.zeros(Nc + 1), np.zeros(Nc + 1)
        self.ah, self.bh = np.zeros(No + 1), np.zeros(No + 1)
        self.Ah = 2.0 * self.mu + (mo + 3) * (self.lam + self.mu)
        self.Bh = -(self.mu * (4 * mo + 2) + 2 * mo * (self.lam + self.mu))
        # one constant K for both regions in M∇²φ = p − K: each region drops the constants of
        # its pieces (D), and gets the radial (D − K)|x − centre|²/(6M). D_in − D_out is formed
        # without cancellation; K ≈ the volume mean of p makes the n = 0 part of ∇φ on r = 1
        # nearly vanish (else u_h would cancel a large smooth field and its projection would
        # leave eps × that field in every mode); an error in K only adds a multiple of x.
        y_in = 0.0 if (self._theta and self._kin <= 1.0) else Y
        y_out = 0.0 if (self._theta and self._kC <= 1.0) else Y
        if self._kin <= 1.0 and self._kC <= 1.0:
            # A₀ − C₀ from the m = 0 value row, a sum of small terms
            a0c0 = self._piv0 * self._theta + self.B[0] + self.C[0] * self._vc0 + np.sum(self._vc0row * self.C[1:])
            din_dout = (y_in - y_out) + a0c0
        else:
            din_dout = ((y_in - y_out) + (self.A[0] if self._kin <= 1.0 else 0.0)
                        - (self.C[0] if self._kC <= 1.0 else 0.0))
        d_out = y_out + (self.C[0] if self._kC <= 1.0 else 0.0)
        self._kcomp_out = (d_out - self._mean_p()) / (3.0 * M)
        self._kcomp = self._kcomp_out + din_dout / (3.0 * M)
        rho_L, z_L = a * s, d + a * t
        fin = self._fields_in(rho_L, z_L, corrections=False, uh=False)
        fout = self._fields_out(rho_L, z_L, corrections=False, uh=False)
        Jr, Jz = fin["u_rho"] - fout["u_rho"], fin["u_z"] - fout["u_z"]
        Jn = _mv(self._proj[:Nc + 1], s * Jr + t * Jz)
        Jt = _mv(self._projt[:Nc + 1], t * Jr - s * Jz)
        self.beta = a * (mc * Jt - Jn) / (2 * mc + 1)
        self.alpha = self.beta - a * Jt
        self.alpha[0] = 0.0
        fo = self._fields_out(s, t, corrections=True, uh=False)
        U = _mv(self._proj[:No + 1], s * fo["u_rho"] + t * fo["u_z"])
        V = _mv(self._projt[:No + 1], t * fo["u_rho"] - s * fo["u_z"])
        self.bh = (mo * V - U) / self.Bh
        self.ah = -V - self.Ah * self.bh
        self.ah[0] = 0.0

    # ------------------------------------------------------------------ fields by region
    def _psi(self, kappa, rt, eps1, eps2, R0):
        """Radial particular ψ of the constant part of p, ∇ψ = e1 x, ∇e1 = e2 x (physical units):
        M∇²ψ = Y(1 − ε₀) for κ ≤ 1 (e1 = Y(1/3 − q₁ε₁)/M = O(κ²)), M∇²ψ = −Yε₀ for κ > 1
        (e1 = −Y q₁ε₁/M, small away from the sphere). The dropped constant is accounted for in
        _solve_u (one constant for both regions)."""
        q = _q_ratios(np.array([kappa]), 2)[:, 0]
        if kappa <= 1.0:
            e1 = self.Y / self.M * _psi_bracket(kappa, rt, eps1, q[1])
        else:
            e1 = -self.Y / self.M * q[1] * eps1
        e2 = -self.Y / self.M * kappa ** 2 * q[1] * q[2] * eps2 / R0 ** 2
        return e1, e2

    def _uh(self, rho, z, polys, out):
        """Add the homogeneous Navier field u_h (about O, unit sphere) to ``out``."""
        S, T, nS1, nnS2, nT1 = polys
        col = (slice(None), None)
        a1 = self.ah[col]
        bA = (self.bh * self.Ah)[col]
        bB = (self.bh * self.Bh)[col]
        aT, anS1, annS2, anT1 = (np.sum(a1 * X, 0) for X in (T, nS1, nnS2, nT1))
        AT, AnS1, AnnS2, AnT1 = (np.sum(bA * X, 0) for X in (T, nS1, nnS2, nT1))
        BS, BT, BnS1 = (np.sum(bB * X, 0) for X in (S, T, nS1))
        r2, rr = rho * rho + z * z, rho * rho
        hoop = aT + r2 * AT + BS
        out["hoop"] += hoop
        out["u_rho"] += rho * hoop
        out["u_z"] += anS1 + r2 * AnS1 + z * BS
        out["du_rho_drho"] += -2 * aT - annS2 + hoop + 2 * rr * AT - 2 * r2 * AT - r2 * AnnS2 + rr * BT
        out["du_rho_dz"] += rho * (anT1 + 2 * z * AT + r2 * AnT1 + BnS1)
        out["du_z_drho"] += rho * (anT1 + 2 * AnS1 + r2 * AnT1 + z * BT)
        out["du_z_dz"] += annS2 + 2 * z * AnS1 + r2 * AnnS2 + BS + z * BnS1

    @staticmethod
    def _add_potential(out, parts, L):
        """Add the gradient/Hessian of a potential given in coordinates scaled by L."""
        _, fr, fz, frr, frz, fzz, hoop = parts
        out["u_rho"] += fr / L
        out["u_z"] += fz / L
        out["du_rho_drho"] += frr / L ** 2
        out["du_rho_dz"] += frz / L ** 2
        out["du_z_drho"] += frz / L ** 2
        out["du_z_dz"] += fzz / L ** 2
        out["hoop"] += hoop / L ** 2

    @staticmethod
    def _add_radial(out, rho, z, e1, e2):
        """u = e1 x, ∇u = e1 I + e2 x xᵀ (x relative to the centre, physical)."""
        out["u_rho"] += e1 * rho
        out["u_z"] += e1 * z
        out["hoop"] += e1
        out["du_rho_drho"] += e1 + e2 * rho * rho
        out["du_rho_dz"] += e2 * rho * z
        out["du_z_drho"] += e2 * rho * z
        out["du_z_dz"] += e1 + e2 * z * z

    def _fields_in(self, rho, z, corrections=True, uh=True):
        """All fields at points inside the lesion (meridian coordinates)."""
        a, N, Y, M = self.a, self.Nc, self.Y, self.M
        out = {k: np.zeros_like(rho) for k in _KEYS}
        rs, zs = rho / a, (z - self.d) / a
        rt = np.hypot(rs, zs)
        polys = _solid(rs, zs, N)
        eps, c, et, et1, et2 = _regular(self._kin, rt, N)
        col = (slice(None), None)
        A = self.A[col]
        pv, pr, pz = _reg_sum(rs, zs, polys, A * eps[:N + 1], A * c[:N + 1, None] * eps[1:N + 2])
        if self._theta:
            ye = -Y * c[0] * eps[1]
            out["p"] += pv - Y * self._kin ** 2 * et[0]
            out["dp_drho"] += (pr + ye * rs) / a
            out["dp_dz"] += (pz + ye * zs) / a
        else:
            out["p"] += pv + Y
            out["dp_drho"] += pr / a
            out["dp_dz"] += pz / a
        g = a * a * A / M
        e = g * et
        if corrections:
            e = e + self.alpha[col]
        self._add_potential(out, _reg_sum(rs, zs, polys, e, g * et1, g * et2), a)
        if self._theta:
            e1, e2 = self._psi(self._kin, rt, eps[1], eps[2], a)
            self._add_radial(out, rho, z - self.d, e1, e2)
        if self._kcomp:
            self._add_radial(out, rho, z - self.d, self._kcomp, 0.0)
        if uh:
            self._uh(rho, z, _solid(rho, z, self.No), out)
        return out

    def _fields_out(self, rho, z, corrections=True, uh=True):
        """All fields at points outside the lesion (meridian coordinates)."""
        a, Nc, No, Y, M = self.a, self.Nc, self.No, self.Y, self.M
        out = {k: np.zeros_like(rho) for k in _KEYS}
        col = (slice(None), None)
        r = np.hypot(rho, z)
        polys = _solid(rho, z, No)
        eps, c, et, et1, et2 = _regular(self._kC, r, No)
        C = self.C[col]
        pv, pr, pz = _reg_sum(rho, z, polys, C * eps[:No + 1], C * c[:No + 1, None] * eps[1:No + 2])
        if self._theta:
            ye = -Y * c[0] * eps[1]
            out["p"] += pv - Y * self._kC ** 2 * et[0]
            out["dp_drho"] += pr + ye * rho
            out["dp_dz"] += pz + ye * z
        else:
            out["p"] += pv + Y
            out["dp_drho"] += pr
            out["dp_dz"] += pz
        if self._kcomp_out:
            self._add_radial(out, rho, z, self._kcomp_out, 0.0)
        g = C / M
        self._add_potential(out, _reg_sum(rho, z, polys, g * et, g * et1, g * et2), 1.0)
        if self._theta:
            e1, e2 = self._psi(self._kC, r, eps[1], eps[2], 1.0)
            self._add_radial(out, rho, z, e1, e2)
        # singular series about the lesion centre
        rp, tp, sp = _axis_frame(rho, z - self.d)
        rt = rp / a
        R, dR, d2R, Rt, dRt, d2Rt, hn = _singular(self._kB, rt, Nc)
        leg = _legendre(tp, Nc)
        B = self.B[col]
        pv, pr, pz = _sing_sum(rt, tp, sp, leg, B * R, B * dR)
        out["p"] += pv
        out["dp_drho"] += pr / a
        out["dp_dz"] += pz / a
        g = a * a * B / M
        Rf, dRf, d2Rf = g * Rt, g * dRt, g * d2Rt
        if corrections:
            n = np.arange(Nc + 1)[col]
            be = self.beta[col]
            Rf = Rf + be * hn
            dRf = dRf - be * (n + 1) * hn / rt
            d2Rf = d2Rf + be * (n + 1) * (n + 2) * hn / rt ** 2
        self._add_potential(out, _sing_sum(rt, tp, sp, leg, Rf, dRf, d2Rf), a)
        if uh:
            self._uh(rho, z, polys, out)
        return out

    # ------------------------------------------------------------------ error estimate
    def _scales(self):
        """max |p|, |∇p|, |u|, |∇u| over a sample of the ball (spheres, axis, interior)."""
        t = self._t[:: max(1, len(self._t) // 64)]
        s = np.sqrt(1 - t * t)
        tt, rr = np.meshgrid(np.linspace(-1, 1, 25), np.linspace(0.0, 1.0, 25))
        pts = [(self.a * s, self.d + self.a * t), (s, t),
               (np.zeros(41), np.linspace(-1, 1, 41)),
               (rr.ravel() * np.sqrt(1 - tt.ravel() ** 2), rr.ravel() * tt.ravel())]
        e = self.eval(np.concatenate([q[0] for q in pts]), np.concatenate([q[1] for q in pts]))
        gp = np.hypot(e["dp_drho"], e["dp_dz"])
        gu = np.sqrt(e["du_rho_drho"] ** 2 + e["du_rho_dz"] ** 2 + e["du_z_drho"] ** 2 + e["du_z_dz"] ** 2
                     + e["hoop"] ** 2)
        sc = {"p": np.max(np.abs(e["p"])), "grad_p": np.max(gp),
              "u": np.max(np.hypot(e["u_rho"], e["u_z"])), "grad_u": np.max(gu)}
        # a field that vanishes (p ≡ Y gives ∇p = u = 0) is measured against 1e-3 of its natural
        # scale max|p|/M; derivatives against max(max|∇f|, max|f|) (f per unit length), since a
        # nearly uniform p (small Lp) has |∇p| ≪ |p| and its modes' rounding, eps·|p|·n/a, would
        # otherwise dominate
        ps = sc["p"] if sc["p"] > 0 else 1.0
        sc["p"] = ps
        sc["u"] = max(sc["u"], 1e-3 * ps / self.M)
        sc["grad_p"] = max(sc["grad_p"], sc["p"])
        sc["grad_u"] = max(sc["grad_u"], sc["u"])
        return {k: float(v) for k, v in sc.items()}

    _GROUP = {"A": "c", "B": "c", "alpha": "c", "beta": "c", "C": "o", "uh": "o"}

    def _weights(self):
        """Per field (p, grad_p, u, grad_u) and series, the size of each degree's contribution,
        and the rounding floor (absolute) below which a contribution is noise."""
        a, M, Nc, No = self.a, self.M, self.Nc, self.No
        nc, no = np.arange(Nc + 1), np.arange(No + 1)
        sB = _s_ratios(np.array([self._kB]), Nc + 1)[:, 0]
        qin = _q_ratios(np.array([self._kin]), Nc + 2)[:, 0]
        qC = _q_ratios(np.array([self._kC]), No + 2)[:, 0]
        A, B, C = np.abs(self.A), np.abs(self.B), np.abs(self.C)
        uA, uB, uC = a * A / (M * (2 * nc + 3)), a * B / (M * (2 * nc + 1)), C / (M * (2 * no + 3))
        ua, ub = np.abs(self.alpha) * nc / a, np.abs(self.beta) * (nc + 1) / a
        # u_h by its degree-n field on r = 1 (where it is largest): the two families nearly
        # cancel there, so their separate sizes would overstate it
        uh = np.maximum(np.abs(self.ah * no + self.bh * (self.Ah * no + self.Bh)),
                        np.abs(self.ah + self.bh * self.Ah) * no)
        guh = np.abs(self.ah * no * (no - 1) + self.bh * (self.Ah * no + self.Bh) * (no + 1)) + (no + 1) * uh
        w = {"p": {"A": A, "B": B, "C": C},
             "grad_p": {"A": A * (nc + self._kin ** 2 * qin[1:Nc + 2]) / a, "B": B * (nc + sB[1:Nc + 2]) / a,
                        "C": C * (no + self._kC ** 2 * qC[1:No + 2])},
             "u": {"A": uA, "B": uB, "C": uC, "alpha": ua, "beta": ub, "uh": uh},
             "grad_u": {"A": uA * (nc + 1) / a, "B": uB * (nc + 2) / a, "C": uC * (no + 1),
                        "alpha": ua * (nc + 1) / a, "beta": ub * (nc + 2) / a, "uh": guh}}
        sc = self._scales()
        self.scales = sc
        # the rounding floor of the projections is ≈ eps √(2N + 1) of the size of the parts,
        # which may exceed the field's own
        P = max(abs(self.Y), sc["p"])
        nat = {"p": P, "grad_p": P / a, "u": P / M, "grad_u": P / (M * a)}
        eps = 64.0 * np.finfo(float).eps * math.sqrt(2 * max(Nc, No) + 1)
        floor = {k: eps * max(nat[k], sc[k]) for k in w}
        return w, floor, sc

    def _tail(self):
        """Tail estimate: per series the largest contribution of its last degrees, extrapolated
        geometrically (ratio from the window before) unless it is at the rounding floor; summed
        over the series of each field, relative to the field's scale."""
        w, floor, sc = self._weights()
        est = {}
        group = {"c": 0.0, "o": 0.0}
        ratio = {"c": 0.0, "o": 0.0}
        at_floor = {"c": True, "o": True}
        for key, series in w.items():
            part = {"c": 0.0, "o": 0.0}
            for name, v in series.items():
                g = self._GROUP[name]
                last = np.max(v[-_WINDOW:])
                prev = np.max(v[-2 * _WINDOW:-_WINDOW])
                if last <= floor[key] or prev <= floor[key]:
                    part[g] += last / sc[key]
                    continue
                at_floor[g] = False
                q = min((last / prev) ** (1.0 / _WINDOW), 0.98)
                ratio[g] = max(ratio[g], q)
                part[g] += last / (1.0 - q) / sc[key]
            est[key] = float(part["c"] + part["o"])
            for g in group:
                group[g] = max(group[g], part[g])
        est["relative"] = max(est["p"], est["grad_p"], est["u"], est["grad_u"])
        est["group"], est["group_ratio"], est["group_floor"] = group, ratio, at_floor
        return est

    # ------------------------------------------------------------------ public evaluation
    def eval(self, rho, z) -> dict:
        """Fields at meridian points (ρ ≥ 0, z) of the closed unit ball (arrays of equal shape):
        p, ∂p/∂ρ, ∂p/∂z, u_ρ, u_z, ∂u_ρ/∂ρ, ∂u_ρ/∂z, ∂u_z/∂ρ, ∂u_z/∂z and hoop = u_ρ/ρ
        (its limit ∂u_ρ/∂ρ on the axis)."""
        rho = np.asarray(rho, float)
        z = np.asarray(z, float)
        if rho.shape != z.shape:
            raise ValidationError(f"rho and z must have equal shapes, got {rho.shape} and {z.shape}")
        shape = rho.shape
        rho, z = rho.ravel(), z.ravel()
        if rho.size and not (np.all(np.isfinite(rho)) and np.all(np.isfinite(z)) and np.all(rho >= 0)):
            raise ValidationError("points must have finite coordinates with rho >= 0")
        if rho.size and np.max(rho * rho + z * z) > (1.0 + 1e-12) ** 2:
            raise ValidationError(f"points must lie in the closed unit ball, got |x| = "
                                  f"{math.sqrt(np.max(rho * rho + z * z)):.17g}")
        if self._trivial:
            out = {k: np.zeros(shape) for k in _KEYS}
            out["p"] += self.Y
            return out
        out = {k: np.empty(rho.size) for k in _KEYS}
        inside = rho * rho + (z - self.d) ** 2 < self.a * self.a
        chunk = max(64, int(2e5 // (max(self.Nc, self.No) + 3)))
        for mask, fn in ((inside, self._fields_in), (~inside, self._fields_out)):
            idx = np.flatnonzero(mask)
            for i in range(0, idx.size, chunk):
                j = idx[i:i + chunk]
                res = fn(rho[j], z[j])
                for k in _KEYS:
                    out[k][j] = res[k]
        return {k: v.reshape(shape) for k, v in out.items()}

    def eval_cartesian(self, X) -> dict:
        """Fields at Cartesian points X (..., 3): p, grad_p (..., 3), u (..., 3),
        grad_u (..., 3, 3) with grad_u[..., i, j] = ∂u_i/∂x_j."""
        X = np.asarray(X, float)
        if X.ndim < 1 or X.shape[-1] != 3:
            raise ValidationError(f"X must have shape (..., 3), got {X.shape}")
        x, y, z = X[..., 0], X[..., 1], X[..., 2]
        rho = np.hypot(x, y)
        safe = np.where(rho > 0, rho, 1.0)
        cp, sp = np.where(rho > 0, x / safe, 1.0), np.where(rho > 0, y / safe, 0.0)
        e = self.eval(rho, z)
        grad_p = np.stack([e["dp_drho"] * cp, e["dp_drho"] * sp, e["dp_dz"]], axis=-1)
        u = np.stack([e["u_rho"] * cp, e["u_rho"] * sp, e["u_z"]], axis=-1)
        G = np.empty(X.shape[:-1] + (3, 3))
        urr, hoop = e["du_rho_drho"], e["hoop"]
        G[..., 0, 0] = cp * cp * urr + sp * sp * hoop
        G[..., 0, 1] = G[..., 1, 0] = cp * sp * (urr - hoop)
        G[..., 1, 1] = sp * sp * urr + cp * cp * hoop
        G[..., 0, 2] = cp * e["du_rho_dz"]
        G[..., 1, 2] = sp * e["du_rho_dz"]
        G[..., 2, 0] = cp * e["du_z_drho"]
        G[..., 2, 1] = sp * e["du_z_drho"]
        G[..., 2, 2] = e["du_z_dz"]
        return {"p": e["p"], "grad_p": grad_p, "u": u, "grad_u": G}

    def total_outflow(self) -> float:
        """∫_{r=1} −∂p/∂r dS over the whole sphere (= Γ ∫ p dS for finite Γ), by Gauss–Legendre
        quadrature in cos θ."""
        if self._trivial:
            return 0.0
        t, w = self._t, self._w
        s = np.sqrt(1 - t * t)
        e = self.eval(s, t)
        return float(-2.0 * math.pi * np.sum(w * (s * e["dp_drho"] + t * e["dp_dz"])))

    def outflow(self) -> float:
        """Outward flux per unit solid angle, :meth:`total_outflow` / 4π: the convention of every
        solution's ``outflow`` (the radial −p′(1), AxisymSolution.outflow)."""
        return self.total_outflow() / (4.0 * math.pi)
