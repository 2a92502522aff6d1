"""Closed-form steady small-strain solution (MODEL.md §2) for piecewise-constant Lp.

With w = Y − p every layer solves (r² w′)′ = k² r² w, k = √Lp, so
w is a combination of sinh(kr)/r and cosh(kr)/r (1 and 1/r when Lp = 0). The
momentum balance integrates to M e = p + c with e = (r²u)′/r², hence

    u(r) = (1/(M r²)) ∫₀^r s² (p + c) ds,       c = −3 ∫₀¹ s² p ds   (u(1) = 0).

Each layer uses a basis that is bounded by O(1) on it, so nothing overflows
for Lp = 1e6 and nothing cancels for Lp → 0:

* k·width ≤ 1: cosh(k(r−m))/r and sinh(k(r−m))/(k r) about the layer midpoint m
  (the core: sinh(kr)/(kr)); integrals in closed form via stable series;
* k·width > 1: exponentials e^{k(r−c)} c/r and e^{−k(r−a)} a/r, normalised at the
  layer end where they peak; ∫ s² w ds = [s² w′]/k² (w solves the ODE).

Where Lp̄ is small, p = Y − w and ∫ s² p = Y r³/3 − ∫ s² w cancel (p ~ Lp̄ Y): the
absolute rounding is eps·Y, i.e. eps·Y/max|p| relative. The evaluation therefore runs
in extended precision (``numpy.longdouble``, eps 1.1e-19 on x86-64) and returns float64;
:meth:`ExactSmallStrain.uncertainty` measures what remains: the float64 evaluation's
difference to the extended one, scaled by the ratio of the two epsilons (×10).
"""
from __future__ import annotations

import math
import threading

import numpy as np

__all__ = ["ExactSmallStrain", "exact_small_strain", "exact_solution", "LaplaceReference"]

_SWITCH = 1.0
_N = np.arange(1, 15)
_FACT_ODD = np.array([math.factorial(2 * n + 1) for n in _N], dtype=np.longdouble)
#: working precision of the closed form
WORK = np.longdouble


def _i1_over_x(y):
    """i₁(y)/y = (y cosh y − sinh y)/y³ for |y| ≤ 1 (series; 1/3 at 0)."""
    y2 = np.asarray(y)[..., None] ** 2
    return np.sum(2 * _N * y2 ** (_N - 1) / _FACT_ODD.astype(y2.dtype), axis=-1)


def _sinhc(x):
    x = np.asarray(x)
    safe = np.where(x == 0, 1.0, x)
    return np.where(np.abs(x) < 1e-10, 1.0 + x * x / 6.0, np.sinh(safe) / safe)


def _scaled_i1(x, shift):
    """e^{−shift} i₁(x), i₁(x) = (x cosh x − sinh x)/x², stable for 0 ≤ x ≤ shift."""
    x = np.asarray(x)
    small = x <= 0.5
    xs = np.where(small, x, 1.0)
    xl = np.where(small, 1.0, x)
    series = xs * _i1_over_x(xs) * np.exp(-shift)
    large = np.exp(xl - shift) * ((xl - 1.0) + (xl + 1.0) * np.exp(-2.0 * xl)) / (2.0 * xl * xl)
    return np.where(small, series, large)


class _Layer:
    """Basis of the homogeneous solutions w on [a, c] with value, derivative, ∫ s² w."""

    def __init__(self, a, c, Lp, dtype):
        self.a, self.c, self.k = dtype(a), dtype(c), np.sqrt(dtype(Lp))
        self.core = a == 0.0
        self.large = self.k * (self.c - self.a) > _SWITCH
        self.m = 0.5 * (a + c)
        self.nb = 1 if self.core else 2

    def basis(self, r):
        """Return (values, derivatives, antiderivative-of-s²w) arrays of shape (nb, len(r))."""
        r = np.asarray(r, dtype=self.k.dtype)
        k, a, c = self.k, self.a, self.c
        if self.core:
            if not self.large:
                x = k * r
                F = _sinhc(x)
                dF = k * x * _i1_over_x(x)
                IF = r ** 3 * _i1_over_x(x)
            else:
                x = k * r
                safe = np.where(r > 0, r, 1.0)
                F = c * np.exp(k * (r - c)) * np.where(r > 0, -np.expm1(-2 * x) / safe, 2 * k)
                dF = 2 * c * k * k * _scaled_i1(x, k * c)
                IF = r * r * dF / (k * k)
            return F[None], dF[None], IF[None]
        if not self.large:
            x = r - self.m
            Sk = x * _sinhc(k * x)                       # sinh(kx)/k
            Ck2 = 0.5 * x * x * _sinhc(0.5 * k * x) ** 2  # (cosh(kx) − 1)/k²
            ch = np.cosh(k * x)
            C, S = ch / r, Sk / r
            dC = (k * k * r * Sk - ch) / (r * r)
            dS = (ch * r - Sk) / (r * r)
            IC = x * Sk - Ck2 + self.m * Sk
            IS = x ** 3 * _i1_over_x(k * x) + self.m * Ck2
            return np.array([C, S]), np.array([dC, dS]), np.array([IC, IS])
        ep, em = np.exp(k * (r - c)), np.exp(-k * (r - a))
        Ep, Em = ep * c / r, em * a / r
        dEp = ep * c * (k * r - 1.0) / (r * r)
        dEm = -em * a * (k * r + 1.0) / (r * r)
        k2 = k * k
        return (np.array([Ep, Em]), np.array([dEp, dEm]),
                np.array([r * r * dEp / k2, r * r * dEm / k2]))


class ExactSmallStrain:
    """Exact steady small-strain (p, u) for an unforced steady scene."""

    def __init__(self, scene, dtype=WORK):
        if scene.forcing is not None:
            raise ValueError("the closed-form solution is for unforced scenes only")
        self.scene, self.dtype = scene, dtype
        self.layers = [_Layer(a, c, Lp, dtype) for a, c, Lp in scene.layers]
        self._coefficients()
        self._integrals()

    def uncertainty(self, P, floor=1e-15) -> dict:
        """Relative rounding error of every reported quantity on the probe P: the float64
        evaluation's difference to this one × eps(work)/eps(float64) × 10 (rounding grows
        with eps; ×10 covers the spread). Without extended precision on the platform the
        float64 rounding itself is assumed, 10·eps·Y over each field's scale."""
        from .quantities import relative_differences, steady_quantities
        e64, eps = np.finfo(np.float64).eps, np.finfo(self.dtype).eps
        mine = steady_quantities(self.solution(), P)         # memoised: shared with a caller's own use
        if eps >= e64:
            return {k: max(floor, 10 * e64 * self.scene.Y / max(v, 1e-300)) for k, v in mine.scales.items()}
        d = relative_differences(steady_quantities(ExactSmallStrain(self.scene, np.float64).solution(), P), mine)
        out = {k: max(floor, 10.0 * d.get(k, 0.0) * eps / e64) for k in {**mine.scales, **d}}
        for k in ("r", "t"):                    # a stretch is 1 + its strain, on a scale ≥ the strain's
            if f"stretch_{k}" in out and f"strain_{k}" in out:
                out[f"stretch_{k}"] = max(out[f"stretch_{k}"], out[f"strain_{k}"])
        return out

    def solution(self, nodes: int = 2001):
        """The closed form as a :class:`~edema_verify.solution.Solution` (so every derived
        quantity, periphery maximum and the outflow come through the same code as a
        backend's); one per instance and node count."""
        from .solution import Solution
        cache = self.__dict__.setdefault("_solutions", {})
        if nodes not in cache:
            R = np.unique(np.concatenate([np.linspace(0.0, 1.0, nodes), self.scene.bounds]))
            e = self.eval(R)
            cache[nodes] = Solution(scene=self.scene, backend="exact", R=R, u=e["u"], p=e["p"], interpolant=self.eval,
                                    message="closed form (MODEL.md §2)")
        return cache[nodes]

    def _coefficients(self):
        s, L = self.scene, self.layers
        offs = np.cumsum([0] + [ly.nb for ly in L])
        n = int(offs[-1])
        A = np.zeros((n, n), dtype=self.dtype)
        rhs = np.zeros(n, dtype=self.dtype)
        row = 0
        for i in range(1, len(L)):
            r = np.array([L[i].a], dtype=self.dtype)
            vl, dl, _ = L[i - 1].basis(r)
            vr, dr, _ = L[i].basis(r)
            A[row, offs[i - 1]:offs[i]] = vl[:, 0]
            A[row, offs[i]:offs[i + 1]] = -vr[:, 0]
            A[row + 1, offs[i - 1]:offs[i]] = dl[:, 0]
            A[row + 1, offs[i]:offs[i + 1]] = -dr[:, 0]
            row += 2
        v1, d1, _ = L[-1].basis(np.array([1.0], dtype=self.dtype))
        G = s.gamma
        if math.isinf(G):
            A[row, offs[-2]:] = v1[:, 0]
            rhs[row] = s.Y
        else:
            A[row, offs[-2]:] = (d1[:, 0] + G * v1[:, 0]) / (1.0 + G)
            rhs[row] = G * s.Y / (1.0 + G)
        self.coef = np.split(_solve_small(A, rhs), offs[1:-1])

    def _w(self, i, r):
        v, d, I = self.layers[i].basis(r)
        cf = self.coef[i]
        return cf @ v, cf @ d, cf @ I

    def _integrals(self):
        # cumulative ∫₀^{R_i} s² w ds at layer starts
        acc = [self.dtype(0.0)]
        for i, ly in enumerate(self.layers):
            _, _, I = self._w(i, np.array([ly.a, ly.c], dtype=self.dtype))
            acc.append(acc[-1] + (I[1] - I[0]))
        self._Wstart = acc
        Y = self.dtype(self.scene.Y)
        self.c = -3.0 * (Y / 3.0 - acc[-1])

    def eval(self, R):
        """Dict of u, du (= u′), p, dp (= p′) at the points R (any shape, 0 ≤ R ≤ 1)."""
        R = np.asarray(R, dtype=float)
        flat = R.ravel()
        out = {k: np.empty_like(flat) for k in ("u", "du", "p", "dp")}
        Y, M, c = self.dtype(self.scene.Y), self.dtype(self.scene.M), self.c
        idx = np.clip(np.searchsorted(np.array(self.scene.edges), flat, side="right"), 0, len(self.layers) - 1)
        for i, ly in enumerate(self.layers):
            sel = idx == i
            if not np.any(sel):
                continue
            r = flat[sel].astype(self.dtype)
            w, dw, Iw = self._w(i, r)
            Iw0 = self._w(i, np.array([ly.a], dtype=self.dtype))[2][0]
            W = self._Wstart[i] + (Iw - Iw0)
            p = Y - w
            I = Y * r ** 3 / 3.0 - W
            safe = np.where(r > 0, r, 1.0)
            u = np.where(r > 0, (I + c * r ** 3 / 3.0) / (M * safe * safe), 0.0)
            e = (p + c) / M
            du = np.where(r > 0, e - 2.0 * u / safe, e / 3.0)
            out["u"][sel], out["du"][sel], out["p"][sel], out["dp"][sel] = u, du, p, -dw
        return {k: v.reshape(R.shape) for k, v in out.items()}

    def fields(self, R):
        from .physics import derived
        e = self.eval(R)
        s = self.scene
        return derived(R, e["u"], e["du"], e["p"], s.lam, s.mu, "small")


def _solve_small(A, b):
    """x = A⁻¹b by Gaussian elimination with partial pivoting in A's own precision
    (numpy.linalg has no extended precision; A is 2 × layers square)."""
    A, b = A.copy(), b.copy()
    n = b.size
    for j in range(n):
        i = j + int(np.argmax(np.abs(A[j:, j])))
        if A[i, j] == 0:
            raise np.linalg.LinAlgError("singular closed-form system")
        A[[j, i]], b[[j, i]] = A[[i, j]], b[[i, j]]
        f = A[j + 1:, j] / A[j, j]
        A[j + 1:] -= f[:, None] * A[j]
        b[j + 1:] -= f * b[j]
    x = np.zeros_like(b)
    for j in range(n - 1, -1, -1):
        x[j] = (b[j] - A[j, j + 1:] @ x[j + 1:]) / A[j, j]
    return x


def exact_small_strain(scene) -> ExactSmallStrain:
    return ExactSmallStrain(scene)


_MPMATH_LOCK = threading.Lock()


class LaplaceReference:
    """Exact dynamic small-strain centre values for constant Lp, Γ = ∞ (MODEL.md §3).

    In Laplace space, with κ² = s/M + Lp and I(κ) = 1/3 − (κ cosh κ − sinh κ)/(κ² sinh κ),

        P(s) = Lp Y / (s (κ² − 3 s I / M)),   p̂(0) = P (1 − κ/sinh κ),
        ê(0) = P (1 − κ/sinh κ − 3 I)/M,      p̂(r) = P (1 − sinh(κr)/(r sinh κ)),

    inverted by Talbot's method (mpmath). Limits: t → ∞ gives the steady closed
    form; s → ∞ gives e(0, t) = Lp Y t (A.5).
    """

    def __init__(self, Lp, Y=1.0, lam=0.5, mu=0.25, dps=30):
        self.Lp, self.Y, self.M, self.dps = Lp, Y, lam + 2 * mu, dps

    def _parts(self, s):
        import mpmath as mp
        k = mp.sqrt(s / self.M + self.Lp)
        coth_term = (k * mp.cosh(k) - mp.sinh(k)) / (k * k * mp.sinh(k))
        I = mp.mpf(1) / 3 - coth_term
        P = self.Lp * self.Y / (s * (k * k - 3 * s * I / self.M))
        return k, I, P

    def _invert(self, F, t):
        import mpmath as mp
        with _MPMATH_LOCK, mp.workdps(self.dps):   # mpmath's precision is global state
            return float(mp.invertlaplace(F, t, method="talbot"))

    def p0(self, t):
        import mpmath as mp

        def F(s):
            k, I, P = self._parts(s)
            return P * (1 - k / mp.sinh(k))
        return np.array([self._invert(F, float(ti)) for ti in np.atleast_1d(t)])

    def e0(self, t):
        import mpmath as mp

        def F(s):
            k, I, P = self._parts(s)
            return P * (1 - k / mp.sinh(k) - 3 * I) / self.M
        return np.array([self._invert(F, float(ti)) for ti in np.atleast_1d(t)])

    def p(self, r, t):
        """p(r, t) (Talbot inversion per point); r > 0 uses P (1 − sinh κr / (r sinh κ))."""
        import mpmath as mp
        out = np.empty((np.size(t), np.size(r)))
        for j, rj in enumerate(np.atleast_1d(r)):
            rj = mp.mpf(float(rj))

            def F(s, rj=rj):
                k, I, P = self._parts(s)
                return P * (1 - (k / mp.sinh(k) if rj == 0 else mp.sinh(k * rj) / (rj * mp.sinh(k))))
            for i, ti in enumerate(np.atleast_1d(t)):
                out[i, j] = self._invert(F, float(ti))
        return out

    def p0_steady(self):
        k = math.sqrt(self.Lp)
        return self.Y * (1.0 - k / math.sinh(k)) if k < 700 else self.Y

    def t_ss(self, t_hi=None):
        """First t with p∞(0) − p(0, t) = p∞(0)/e (Brent's method)."""
        from scipy.optimize import brentq
        pinf = self.p0_steady()
        h = lambda t: (pinf - self.p0(t)[0]) - pinf / math.e
        hi = t_hi or 10.0 / max(self.Lp, 1.0)
        lo = hi * 1e-6
        while h(hi) > 0:
            hi *= 2
        return float(brentq(h, lo, hi, xtol=1e-15, rtol=1e-10))


def exact_solution(scene, nodes: int = 2001):
    """:meth:`ExactSmallStrain.solution` of a fresh closed form."""
    return ExactSmallStrain(scene).solution(nodes)
