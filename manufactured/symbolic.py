"""Manufactured forcing derived with sympy from the physics core's own expressions.

Given chosen fields u(R) (odd) and p(R) (even), the forcing that makes them exact
solutions follows from the residuals stated in :mod:`edema_verify.scene`:

    q = −[(R² m̂ p′)′ / R² + Ĵ Lp (Y − p)],
    b = −[(R² S_RR)′ − 2R S_ΘΘ − R² ĉ p′] / R²,
    u_outer = u(1),   p_outer = p(1) + m̂ p′ / (ĉ Γ) at R = 1   (Γ = ∞: p(1)),

where S_RR, S_ΘΘ, m̂, Ĵ, ĉ are the very functions of :mod:`edema_verify.physics`
applied to sympy expressions. :func:`check` verifies the result independently
against the paper's equations (4.2)–(4.5) (small strain: (A.10)–(A.11) at steady
state and (2.12)), written out here from the paper, not from the physics core.
"""
from __future__ import annotations

import math

import sympy as sp

from edema_verify import physics

R, LP = sp.symbols("R L_p", positive=True)
T = sp.symbols("t", nonnegative=True)


def forcing_expressions(u, p, kinematics, lam, mu, Y):
    """Sympy expressions (q(R, Lp), b(R)) and the strains for fields u, p."""
    er, et = sp.diff(u, R), sp.cancel(u / R)
    Srr, Stt = physics.stresses(er, et, lam, mu, kinematics)
    m, J, c = physics.fluid_coefficients(er, et, kinematics)
    dp = sp.diff(p, R)
    q = -(sp.diff(R ** 2 * m * dp, R) / R ** 2 + J * LP * (Y - p))
    b = -(sp.diff(R ** 2 * Srr, R) - 2 * R * Stt - R ** 2 * c * dp) / R ** 2
    return q, b, (er, et, m, c)


def boundary_data(u, p, kinematics, gamma):
    er, et = sp.diff(u, R), sp.cancel(u / R)
    m, _, c = physics.fluid_coefficients(er, et, kinematics)
    u1 = float(u.subs(R, 1))
    if math.isinf(gamma):
        return u1, float(p.subs(R, 1))
    if gamma == 0:
        raise ValueError("a manufactured case with gamma = 0 needs p'(1) = 0; choose gamma > 0")
    return u1, float((p + m * sp.diff(p, R) / (c * gamma)).subs(R, 1))


def check(u, p, q, b, kinematics, lam, mu, Y, Lps=(0.1, 10.0), digits=50) -> float:
    """Largest paper-form residual of (u, p) with forcing (q, b), evaluated in
    ``digits``-digit arithmetic at 25 points of (0, 1] for each Lp in ``Lps``
    (sympy's simplify is too slow to prove these zero). Measured: ≲ 3e-15 for the
    cases here, against ≳ 4e-3 when the forcing is perturbed by 0.1 %."""
    if kinematics == "finite":
        f = R + u
        fp = sp.diff(f, R)
        J = f ** 2 * fp / R ** 2
        SRR = (mu * (fp ** 2 - 1) + lam * J * (J - 1)) / fp                     # (4.4)
        STT = (R / f) * (mu * (f ** 2 / R ** 2 - 1) + lam * J * (J - 1))          # (4.5)
        mass = -(1 / J) / R ** 2 * sp.diff(R ** 2 * J / fp ** 2 * sp.diff(p, R), R) - LP * (Y - p) - q / J  # (4.2)
        mom = sp.diff(SRR, R) + 2 * (SRR - STT) / R - f ** 2 / R ** 2 * sp.diff(p, R) + b                # (4.3)
    else:
        e = sp.diff(R ** 2 * u, R) / R ** 2
        mass = -sp.diff(R ** 2 * sp.diff(p, R), R) / R ** 2 - LP * (Y - p) - q              # (A.11), steady
        mom = (lam + 2 * mu) * sp.diff(e, R) - sp.diff(p, R) + b                           # (A.10)
    import mpmath
    worst = 0.0
    with mpmath.workdps(digits):
        fns = [sp.lambdify((R, LP), expr, "mpmath") for expr in (mass, mom)]
        for k in range(1, 26):
            x = mpmath.mpf(k) / 25
            for Lp in Lps:
                for fn in fns:
                    worst = max(worst, float(abs(fn(x, mpmath.mpf(Lp)))))
    return worst


def lambdify_forcing(q, b):
    """numpy callables in the Forcing signature: mass(R, Lp, t), momentum(R, t).

    The expressions hold removable 1/R singularities (u/R and its derivatives), so
    R = 0 takes the symbolic limit."""
    import numpy as np
    fq, fb = sp.lambdify((R, LP), q, "numpy"), sp.lambdify((R,), b, "numpy")
    fq0 = sp.lambdify((LP,), sp.limit(q, R, 0), "numpy")
    b0 = float(sp.limit(b, R, 0))

    def mass(Rv, Lp, t=0.0):
        Rv = np.asarray(Rv, dtype=float)
        pos = Rv > 0
        return np.where(pos, fq(np.where(pos, Rv, 1.0), Lp), fq0(Lp) + 0.0 * Rv)

    def momentum(Rv, t=0.0):
        Rv = np.asarray(Rv, dtype=float)
        pos = Rv > 0
        return np.where(pos, fb(np.where(pos, Rv, 1.0)), b0)
    return mass, momentum


# ---- dynamic small strain (Appendix A) ---------------------------------------
def dynamic_fields(p, lam, mu):
    """u(R, t) and e(R, t) that satisfy (A.10) with u(1) = 0 exactly for a chosen p(R, t):
    M e − p = c(t), c = −3 ∫₀¹ R² p dR, u = R⁻² ∫₀^R s² e ds (no body force needed)."""
    M = lam + 2 * mu
    s = sp.symbols("s", positive=True)
    c = -3 * sp.integrate(R ** 2 * p, (R, 0, 1))
    e = (p + c) / M
    u = sp.integrate((s ** 2 * e.subs(R, s)), (s, 0, R)) / R ** 2
    return u, e


def dynamic_forcing(p, lam, mu, Y):
    """Mass forcing q(R, Lp, t) = ∂t e − R⁻² (R² p′)′ − Lp (Y − p) and its rate ∂t q."""
    _, e = dynamic_fields(p, lam, mu)
    q = sp.diff(e, T) - sp.diff(R ** 2 * sp.diff(p, R), R) / R ** 2 - LP * (Y - p)
    return q, sp.diff(q, T)


def check_dynamic(u, p, q, lam, mu, Y, Lps=(0.1, 10.0), times=(0.0, 0.3, 1.7), digits=50) -> float:
    """Largest residual of (A.10), (A.11) (written out from the paper) and u(1) = 0."""
    import mpmath
    e = sp.diff(R ** 2 * u, R) / R ** 2
    mass = sp.diff(e, T) - sp.diff(R ** 2 * sp.diff(p, R), R) / R ** 2 - LP * (Y - p) - q   # (A.11)
    mom = (lam + 2 * mu) * sp.diff(e, R) - sp.diff(p, R)                                      # (A.10)
    worst = 0.0
    with mpmath.workdps(digits):
        fns = [sp.lambdify((R, LP, T), expr, "mpmath") for expr in (mass, mom)]
        fu1 = sp.lambdify((T,), u.subs(R, 1), "mpmath")
        for tt in times:
            worst = max(worst, float(abs(fu1(mpmath.mpf(tt)))))
            for k in range(1, 21):
                x = mpmath.mpf(k) / 20
                for Lp in Lps:
                    for fn in fns:
                        worst = max(worst, float(abs(fn(x, mpmath.mpf(Lp), mpmath.mpf(tt)))))
    return worst


def lambdify_dynamic(expr):
    """numpy callable f(R, Lp, t) of an expression with a removable singularity at R = 0."""
    import numpy as np
    f = sp.lambdify((R, LP, T), expr, "numpy")
    f0 = sp.lambdify((LP, T), sp.limit(expr, R, 0), "numpy")

    def fn(Rv, Lp, t):
        Rv = np.asarray(Rv, dtype=float)
        pos = Rv > 0
        return np.where(pos, f(np.where(pos, Rv, 1.0), Lp, t), f0(Lp, t) + 0.0 * Rv)
    return fn
