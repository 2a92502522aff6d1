"""Manufactured lesion scenes in the meridian plane: chosen u_ρ(ρ, z), u_z(ρ, z), p(ρ, z),
forcing derived with sympy from the very functions the backends assemble.

For fields that are not radial (they depend on ρ and z separately) the forcing that
makes them exact solutions of the residual convention of :mod:`edema_verify.lesions` is

    q = −(∇·Q + s),   b = −∇·T,   u_outer = u|_{r=1},   p_outer = p + Q·N / (Γ R)|_{r=1}  (Γ = ∞: p)

with Q, s, T, R the functions of :mod:`edema_verify.backends.forms` applied to sympy
expressions (H from :func:`~edema_verify.backends.forms.axisym_gradient`) and the
cylindrical divergences (T_ρφ = T_zφ = 0 by axisymmetry)

    ∇·Q = ∂ρQ_ρ + Q_ρ/ρ + ∂zQ_z,
    (∇·T)_ρ = ∂ρT_ρρ + ∂zT_ρz + (T_ρρ − T_φφ)/ρ,   (∇·T)_z = ∂ρT_zρ + ∂zT_zz + T_zρ/ρ.

Regularity on the axis needs u_ρ odd and u_z, p even in ρ (functions of ρ²). :func:`check`
verifies a forcing independently, in Cartesian coordinates with sympy's own matrices
and the model's equations written out from the paper (not from forms.py).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import sympy as sp

from edema_verify.backends import forms
from edema_verify.lesions import FieldForcing, LesionScene

__all__ = ["RHO", "Z", "LP", "forcing_expressions", "boundary_pressure", "check", "AxisymCase", "case", "CASES",
           "names", "radial_exact_rz"]

RHO = sp.Symbol("rho", positive=True)
Z = sp.Symbol("z", real=True)
LP = sp.Symbol("L_p", nonnegative=True)


def _grad(f):
    return (sp.diff(f, RHO), sp.diff(f, Z))


def _fields(u_rho, u_z, p):
    H = forms.axisym_gradient(u_rho, u_z, _grad(u_rho), _grad(u_z), RHO)
    return H, forms.axisym_vector(*_grad(p))


def forcing_expressions(u_rho, u_z, p, kinematics, lam, mu, Y):
    """Sympy (q(ρ, z, Lp), b_ρ, b_z) for the chosen fields (module docstring)."""
    H, gp = _fields(u_rho, u_z, p)
    Q = forms.flux(H, gp, kinematics)
    s = forms.source(H, p, LP, Y, kinematics)
    T = forms.stress(H, p, lam, mu, kinematics)
    divQ = sp.diff(Q[0], RHO) + Q[0] / RHO + sp.diff(Q[1], Z)
    div_r = sp.diff(T[0, 0], RHO) + sp.diff(T[0, 1], Z) + (T[0, 0] - T[2, 2]) / RHO
    div_z = sp.diff(T[1, 0], RHO) + sp.diff(T[1, 1], Z) + T[1, 0] / RHO
    return -(divQ + s), -div_r, -div_z


def boundary_pressure(u_rho, u_z, p, kinematics, gamma):
    """p_outer(ρ, z) on r = 1: p + Q·N/(Γ R) (Γ = ∞: p; Γ = 0 refused: it fixes the flux only)."""
    if math.isinf(gamma):
        return p
    if gamma == 0:
        raise ValueError("a manufactured case with gamma = 0 needs zero outer flux; choose gamma > 0")
    H, gp = _fields(u_rho, u_z, p)
    N = forms.axisym_vector(RHO, Z)                         # the outward normal where ρ² + z² = 1
    Q = forms.flux(H, gp, kinematics)
    return p + forms.dot(Q, N) / (gamma * forms.robin_factor(H, N, kinematics))


def _cartesian_fields(u_rho, u_z, p):
    x, y, z = sp.symbols("x y z", real=True)
    r = sp.sqrt(x ** 2 + y ** 2)
    sub = {RHO: r, Z: z}
    g = sp.cancel(u_rho / RHO)                              # u_ρ/ρ: regular at the axis
    u = sp.Matrix([g.subs(sub) * x, g.subs(sub) * y, u_z.subs(sub)])
    return (x, y, z), u, p.subs(sub)


def check(u_rho, u_z, p, q, b_rho, b_z, kinematics, lam, mu, Y, Lps=(0.1, 10.0), points=8, digits=50,
          seed=3) -> float:
    """Largest residual of the model's equations at random points of the ball, in Cartesian
    coordinates and ``digits``-digit arithmetic, with the stresses and fluxes written out here
    from the paper with mpmath matrices (not from forms.py or physics3d.py):

        Div(P − p J F⁻ᵀ) + b,   Div(J F⁻¹F⁻ᵀ ∇p) + J Lp (Y − p) + q,
        P = μ(F − F⁻ᵀ) + λJ(J − 1)F⁻ᵀ (2.11); small strain P − pJF⁻ᵀ → λ tr ε I + 2μ ε − p I (2.12),
        J F⁻¹F⁻ᵀ → I, J → 1.

    The divergences are fourth-order central differences with step 1e-10, exact far below
    the rounding of double precision at this working precision."""
    import mpmath
    (x, y, z), u, pc = _cartesian_fields(u_rho, u_z, p)
    X = sp.Matrix([x, y, z])
    r = sp.sqrt(x ** 2 + y ** 2)
    sub = {RHO: r, Z: z}
    G = sp.lambdify((x, y, z), u.jacobian(X), "mpmath")
    fp = sp.lambdify((x, y, z), pc, "mpmath")
    fgp = sp.lambdify((x, y, z), sp.Matrix([sp.diff(pc, v) for v in X]), "mpmath")
    fq = sp.lambdify((x, y, z, LP), q.subs(sub), "mpmath")
    fb = sp.lambdify((x, y, z), sp.Matrix([b_rho.subs(sub) * x / r, b_rho.subs(sub) * y / r, b_z.subs(sub)]),
                     "mpmath")
    I = mpmath.eye(3)

    def T_and_Q(v):
        F = I + mpmath.matrix(G(*v))
        pv, gp = fp(*v), mpmath.matrix(fgp(*v))
        if kinematics == "small":
            e = (F - I + (F - I).T) / 2
            return lam * (e[0, 0] + e[1, 1] + e[2, 2]) * I + 2 * mu * e - pv * I, gp, mpmath.mpf(1)
        J = mpmath.det(F)
        Fi = mpmath.inverse(F)
        P = mu * (F - Fi.T) + lam * J * (J - 1) * Fi.T
        return P - pv * J * Fi.T, J * Fi * Fi.T * gp, J

    rng = np.random.default_rng(seed)
    worst = 0.0
    with mpmath.workdps(digits):
        h = mpmath.mpf("1e-10")
        for _ in range(points):
            c = rng.normal(size=3)
            c *= rng.uniform(0.1, 0.95) / np.linalg.norm(c)
            v = [mpmath.mpf(float(t)) for t in c]
            divT, divQ = mpmath.matrix(3, 1), mpmath.mpf(0)
            for j in range(3):
                for k, wgt in ((2, -1), (1, 8), (-1, -8), (-2, 1)):
                    w = list(v)
                    w[j] += k * h
                    T, Q, _ = T_and_Q(w)
                    for i in range(3):
                        divT[i] += wgt * T[i, j] / (12 * h)
                    divQ += wgt * Q[j] / (12 * h)
            _, _, J = T_and_Q(v)
            b = mpmath.matrix(fb(*v))
            worst = max(worst, *(float(abs(divT[i] + b[i])) for i in range(3)))
            for Lp in Lps:
                Lp = mpmath.mpf(Lp)
                worst = max(worst, float(abs(divQ + J * Lp * (Y - fp(*v)) + fq(*v, Lp))))
    return worst


def _regular(expr, args, symbolic=True, parity=1):
    """A numpy callable of ``expr`` in (ρ, z, *rest), its ρ → 0 limit taken on the axis: by sympy
    (``symbolic``), or, for the large finite-strain expressions (whose sympy limit took minutes),
    from the values at ρ = ε, 2ε (ε = 1e-4) extrapolated in ρ² for an even expression (error O(ε⁴)
    plus rounding/ε ≈ 1e-12), 0 for an odd one (``parity`` −1, e.g. b_ρ). The solver itself
    evaluates the forcing only at interior quadrature points (ρ > 0)."""
    f = sp.lambdify((RHO, Z) + tuple(args), expr, "numpy")
    if symbolic:
        f0 = sp.lambdify((Z,) + tuple(args), sp.limit(expr, RHO, 0), "numpy")
    else:
        eps = 1e-4
        f0 = ((lambda z, *rest: (4.0 * f(eps, z, *rest) - f(2 * eps, z, *rest)) / 3.0) if parity > 0 else
              (lambda z, *rest: 0.0 * z))

    def fn(rho, z, *rest):
        rho = np.asarray(rho, dtype=float)
        on = rho == 0
        return np.where(on, f0(z, *rest) + 0 * rho, f(np.where(on, 1.0, rho), z, *rest) + 0 * rho)
    return fn


def _meridian(X):
    X = np.asarray(X, dtype=float)
    rho = np.hypot(X[..., 0], X[..., 1])
    on = rho == 0
    c = np.where(on, 1.0, X[..., 0] / np.where(on, 1.0, rho))
    s = np.where(on, 0.0, X[..., 1] / np.where(on, 1.0, rho))
    return rho, X[..., 2], c, s


@dataclass(frozen=True)
class AxisymCase:
    """A manufactured lesion scene and its exact fields (sympy expressions in ρ, z)."""
    name: str
    scene: LesionScene
    u_rho: object
    u_z: object
    p: object

    @functools.cached_property
    def _exact(self):
        out = {}
        for k, e in (("p", self.p), ("u_rho", self.u_rho), ("u_z", self.u_z)):
            out[k] = sp.lambdify((RHO, Z), e, "numpy")
            out["d" + k] = (sp.lambdify((RHO, Z), sp.diff(e, RHO), "numpy"),
                            sp.lambdify((RHO, Z), sp.diff(e, Z), "numpy"))
        out["hoop"] = sp.lambdify((RHO, Z), sp.cancel(self.u_rho / RHO), "numpy")
        return out

    def exact_rz(self, rho, z) -> dict:
        """Meridian fields at (ρ, z), the names of the solution's ``eval_rz``."""
        f = self._exact
        rho, z = np.broadcast_arrays(np.asarray(rho, dtype=float), np.asarray(z, dtype=float))
        o = 0 * rho
        return {"p": f["p"](rho, z) + o, "dp_drho": f["dp"][0](rho, z) + o, "dp_dz": f["dp"][1](rho, z) + o,
                "u_rho": f["u_rho"](rho, z) + o, "u_z": f["u_z"](rho, z) + o,
                "du_rho_drho": f["du_rho"][0](rho, z) + o, "du_rho_dz": f["du_rho"][1](rho, z) + o,
                "du_z_drho": f["du_z"][0](rho, z) + o, "du_z_dz": f["du_z"][1](rho, z) + o,
                "hoop": f["hoop"](rho, z) + o}


def radial_exact_rz(evaluate):
    """Meridian fields (the names of ``eval_rz``) of a spherically symmetric answer, given
    ``evaluate(R) -> {"u", "du", "p", "dp"}`` (e.g. ExactSmallStrain(scene).eval): u_ρ = u ρ/r,
    u_z = u z/r, ∂ρu_ρ = u′ sin²θ + (u/r) cos²θ, ∂z u_ρ = ∂ρ u_z = (u′ − u/r) sinθ cosθ, ..."""
    def exact_rz(rho, z):
        rho, z = np.broadcast_arrays(np.asarray(rho, dtype=float), np.asarray(z, dtype=float))
        r = np.hypot(rho, z)
        e = evaluate(r.ravel())
        u, du, p, dp = (np.asarray(e[k]).reshape(r.shape) for k in ("u", "du", "p", "dp"))
        c = r == 0
        safe = np.where(c, 1.0, r)
        s_, c_ = np.where(c, 0.0, rho / safe), np.where(c, 1.0, z / safe)
        uor = np.where(c, du, u / safe)
        return {"p": p, "dp_drho": dp * s_, "dp_dz": dp * c_, "u_rho": u * s_, "u_z": u * c_,
                "du_rho_drho": du * s_ ** 2 + uor * c_ ** 2, "du_rho_dz": (du - uor) * s_ * c_,
                "du_z_drho": (du - uor) * s_ * c_, "du_z_dz": du * c_ ** 2 + uor * s_ ** 2, "hoop": uor}
    return exact_rz


def _build(name, u_rho, u_z, p, a, d, Lp_lesion, Lp_tissue, gamma, kinematics="small", lam=0.5, mu=0.25, Y=1.0):
    q, b_rho, b_z = forcing_expressions(u_rho, u_z, p, kinematics, lam, mu, Y)
    exact = kinematics == "small"
    fq = _regular(q, (LP,), exact)
    fb = (_regular(b_rho, (), exact, parity=-1), _regular(b_z, (), exact))
    fu = (sp.lambdify((RHO, Z), u_rho, "numpy"), sp.lambdify((RHO, Z), u_z, "numpy"))
    fpo = _regular(boundary_pressure(u_rho, u_z, p, kinematics, gamma), (), exact)

    def mass(X, Lp):
        rho, z, _, _ = _meridian(X)
        return fq(rho, z, Lp)

    def momentum(X):
        rho, z, c, s = _meridian(X)
        br, bz = fb[0](rho, z), fb[1](rho, z)
        return np.stack([br * c, br * s, bz + 0 * br], -1)

    def u_outer(X):
        rho, z, c, s = _meridian(X)
        ur, uz = fu[0](rho, z) + 0 * rho, fu[1](rho, z) + 0 * rho
        return np.stack([ur * c, ur * s, uz], -1)

    def p_outer(X):
        rho, z, _, _ = _meridian(X)
        return fpo(rho, z)

    fo = FieldForcing(mass=mass, momentum=momentum, u_outer=u_outer, p_outer=p_outer, name=name)
    sc = LesionScene.off_centre(a=a, d=d, Lp_lesion=Lp_lesion, Lp_tissue=Lp_tissue, name=name,
                                kinematics=kinematics, gamma=gamma, lam=lam, mu=mu, Y=Y, forcing=fo)
    return AxisymCase(name=name, scene=sc, u_rho=u_rho, u_z=u_z, p=p)


#: fields that depend on ρ and z separately (u_ρ odd, u_z and p even in ρ)
U_RHO = RHO * (sp.Rational(1, 50) + Z / 40 - RHO ** 2 / 100 + Z ** 2 / 50)
U_Z = sp.sin(sp.Rational(6, 5) * Z) / 50 + RHO ** 2 * (1 - Z) / 100
P = sp.Rational(2, 5) + sp.Rational(3, 10) * sp.cos(sp.Rational(11, 10) * Z + sp.Rational(3, 10)) \
    + RHO ** 2 / 10 - RHO ** 2 * Z / 5

CASES = {
    # name: (a, d, Lp_lesion, Lp_tissue, gamma[, kinematics])
    "axisym-robin": (0.25, 0.3, 10.0, 0.1, 2.0),
    "axisym-dirichlet": (0.3, 0.1, 4.0, 0.5, math.inf),
    # finite strain: u_outer ≠ 0 moves the outer surface, so the Robin area factor J|F⁻ᵀN| ≠ 1
    "axisym-robin-finite": (0.25, 0.3, 10.0, 0.1, 2.0, "finite"),
}


@functools.lru_cache(maxsize=None)
def case(name: str) -> AxisymCase:
    """A manufactured case (sympy runs only here, once)."""
    from edema_verify.errors import ValidationError
    if name not in CASES:
        raise ValidationError(f"axisymmetric manufactured case must be one of {', '.join(CASES)}, got {name!r}")
    a, d, L1, L2, G, *kin = CASES[name]
    return _build(name, U_RHO, U_Z, P, a, d, L1, L2, G, kinematics=kin[0] if kin else "small")


def names():
    return list(CASES)
