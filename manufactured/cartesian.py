"""Manufactured lesion scenes in Cartesian coordinates: chosen u(x, y, z), p(x, y, z) with no
symmetry at all, forcing derived with sympy from the very functions the backends assemble.

The forcing that makes the chosen fields exact solutions of the residual convention of
:mod:`edema_verify.lesions` is

    q = −(∇·Q + s),   b = −∇·T,   u_outer = u|_{|X|=1},   p_outer = p + Q·N / (Γ R)|_{|X|=1}  (Γ = ∞: p)

with Q, s, T, R the functions of :mod:`edema_verify.backends.forms` applied to sympy object
arrays (H = the sympy Jacobian of u, ∇p its gradient) and N = X/|X|. q depends on the local Lp
(a sympy symbol), so it absorbs the Lp jump at a lesion surface. :func:`check` verifies a case
independently: the model's equations written out with mpmath matrices from the paper (not from
forms.py), divergences by high-precision differences, at random points.
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import sympy as sp

from edema_verify.backends import forms
from edema_verify.lesions import FieldForcing, Lesion, LesionScene

__all__ = ["XYZ", "LP", "forcing_expressions", "boundary_pressure", "CartesianCase", "case", "CASES", "names",
           "check"]

XYZ = sp.symbols("x y z", real=True)
LP = sp.Symbol("L_p", nonnegative=True)


def _H(u):
    return np.array([[sp.diff(u[i], v) for v in XYZ] for i in range(3)], dtype=object)


def _grad(p):
    return np.array([sp.diff(p, v) for v in XYZ], dtype=object)


def forcing_expressions(u, p, kinematics, lam, mu, Y):
    """Sympy (q(x, y, z, Lp), [b_x, b_y, b_z]) for the chosen fields (module docstring)."""
    H, gp = _H(u), _grad(p)
    Q = forms.flux(H, gp, kinematics)
    s = forms.source(H, p, LP, Y, kinematics)
    T = forms.stress(H, p, lam, mu, kinematics)
    divQ = sum(sp.diff(Q[b], XYZ[b]) for b in range(3))
    b = [-sum(sp.diff(T[a, c], XYZ[c]) for c in range(3)) for a in range(3)]
    return -(divQ + s), b


def boundary_pressure(u, p, kinematics, gamma):
    """p_outer on |X| = 1: p + Q·N/(Γ R) with N = X/|X| (Γ = ∞: p; Γ = 0 refused)."""
    if math.isinf(gamma):
        return p
    if gamma == 0:
        raise ValueError("a manufactured case with gamma = 0 needs zero outer flux; choose gamma > 0")
    H, gp = _H(u), _grad(p)
    r = sp.sqrt(sum(v * v for v in XYZ))
    N = np.array([v / r for v in XYZ], dtype=object)
    Q = forms.flux(H, gp, kinematics)
    return p + forms.dot(Q, N) / (gamma * forms.robin_factor(H, N, kinematics))


def _numpy(expr, extra=()):
    f = sp.lambdify(tuple(XYZ) + tuple(extra), expr, "numpy", cse=True)

    def fn(X, *rest):
        X = np.asarray(X, dtype=float)
        return np.asarray(f(X[..., 0], X[..., 1], X[..., 2], *rest), dtype=float) + 0 * X[..., 0]
    return fn


@dataclass(frozen=True)
class CartesianCase:
    """A manufactured lesion scene and its exact fields (sympy expressions in x, y, z)."""
    name: str
    scene: LesionScene
    u: tuple
    p: object

    @functools.cached_property
    def _exact(self):
        H, gp = _H(self.u), _grad(self.p)
        return {"p": _numpy(self.p), "u": [_numpy(e) for e in self.u], "grad_p": [_numpy(e) for e in gp],
                "grad_u": [[_numpy(H[i, j]) for j in range(3)] for i in range(3)]}

    def exact(self, X) -> dict:
        """p, u (..., 3), ∇p (..., 3), ∇u (..., 3, 3) at Cartesian X (..., 3)."""
        f = self._exact
        return {"p": f["p"](X), "u": np.stack([g(X) for g in f["u"]], -1),
                "grad_p": np.stack([g(X) for g in f["grad_p"]], -1),
                "grad_u": np.stack([np.stack([g(X) for g in row], -1) for row in f["grad_u"]], -2)}


def _build(name, u, p, lesions, Lp_tissue, gamma, kinematics, lam=0.5, mu=0.25, Y=1.0):
    q, b = forcing_expressions(u, p, kinematics, lam, mu, Y)
    fq = _numpy(q, (LP,))
    fb = [_numpy(e) for e in b]
    fu = [_numpy(e) for e in u]
    fpo = _numpy(boundary_pressure(u, p, kinematics, gamma))
    fo = FieldForcing(mass=lambda X, Lp: fq(X, Lp), momentum=lambda X: np.stack([g(X) for g in fb], -1),
                      u_outer=lambda X: np.stack([g(X) for g in fu], -1), p_outer=fpo, name=name)
    sc = LesionScene(name=name, kinematics=kinematics, Lp_tissue=Lp_tissue, lesions=lesions, Y=Y, gamma=gamma,
                     lam=lam, mu=mu, forcing=fo)
    return CartesianCase(name=name, scene=sc, u=tuple(u), p=p)


x, y, z = XYZ
#: fields without any symmetry (no axis, no mirror plane)
U = (sp.Rational(3, 100) * sp.sin(sp.Rational(13, 10) * y + sp.Rational(2, 5)) * (1 + z / 2) + x * z / 50,
     sp.Rational(1, 40) * sp.cos(sp.Rational(9, 10) * x - sp.Rational(7, 10) * z) + y ** 2 / 100 - x * y / 60,
     sp.Rational(1, 50) * sp.sin(sp.Rational(11, 10) * x * y + sp.Rational(3, 5) * z) - sp.Rational(3, 200) * x)
P = sp.Rational(2, 5) + sp.Rational(3, 10) * sp.cos(sp.Rational(11, 10) * x + sp.Rational(3, 10)) * (1 + y / 5) \
    + y * z / 10 - x ** 2 / 20

_LESION = (Lesion(centre=(0.15, -0.1, 0.2), radii=(0.35, 0.3, 0.4), Lp=10.0, name="lesion"),)
CASES = {
    # name: (lesions, Lp_tissue, gamma, kinematics)
    "cartesian-small": (_LESION, 0.5, 2.0, "small"),
    "cartesian-finite": (_LESION, 0.5, 2.0, "finite"),
    "cartesian-dirichlet": (_LESION, 0.5, math.inf, "small"),
}


@functools.lru_cache(maxsize=None)
def case(name: str) -> CartesianCase:
    """A manufactured case (sympy runs only here, once)."""
    from edema_verify.errors import ValidationError
    if name not in CASES:
        raise ValidationError(f"Cartesian manufactured case must be one of {', '.join(CASES)}, got {name!r}")
    lesions, L2, G, kin = CASES[name]
    return _build(name, U, P, lesions, L2, G, kin)


def names():
    return list(CASES)


def check(c: CartesianCase, points=6, digits=40, seed=4, Lps=(0.1, 10.0)) -> float:
    """Largest residual of the model's equations (written out here with mpmath matrices from the
    paper, not from forms.py) at random points of the ball for the case's fields and forcing:
    Div(P − p J F⁻ᵀ) + b and Div(J F⁻¹F⁻ᵀ ∇p) + J Lp (Y − p) + q, P = μ(F − F⁻ᵀ) + λJ(J − 1)F⁻ᵀ
    (small strain: λ tr ε I + 2μ ε − p I and ∇p), fourth-order central differences with step 1e-10
    at ``digits`` digits."""
    import mpmath
    s = c.scene
    kin, lam, mu, Y = s.kinematics, s.lam, s.mu, s.Y
    X = sp.Matrix(XYZ)
    G = sp.lambdify(XYZ, sp.Matrix(c.u).jacobian(X), "mpmath")
    fp = sp.lambdify(XYZ, c.p, "mpmath")
    fgp = sp.lambdify(XYZ, sp.Matrix([sp.diff(c.p, v) for v in XYZ]), "mpmath")
    q, b = forcing_expressions(c.u, c.p, kin, lam, mu, Y)
    fq = sp.lambdify(tuple(XYZ) + (LP,), q, "mpmath")
    fb = sp.lambdify(XYZ, sp.Matrix(b), "mpmath")
    I = mpmath.eye(3)

    def T_and_Q(v):
        F = I + mpmath.matrix(G(*v))
        pv, gp = fp(*v), mpmath.matrix(fgp(*v))
        if kin == "small":
            e = (F - I + (F - I).T) / 2
            return lam * (e[0, 0] + e[1, 1] + e[2, 2]) * I + 2 * mu * e - pv * I, gp, mpmath.mpf(1)
        J = mpmath.det(F)
        Fi = mpmath.inverse(F)
        Pk = mu * (F - Fi.T) + lam * J * (J - 1) * Fi.T
        return Pk - pv * J * Fi.T, J * Fi * Fi.T * gp, J

    rng = np.random.default_rng(seed)
    worst = 0.0
    with mpmath.workdps(digits):
        h = mpmath.mpf("1e-10")
        for _ in range(points):
            v0 = rng.normal(size=3)
            v0 *= rng.uniform(0.1, 0.95) / np.linalg.norm(v0)
            v = [mpmath.mpf(float(t)) for t in v0]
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
            bb = mpmath.matrix(fb(*v))
            worst = max(worst, *(float(abs(divT[i] + bb[i])) for i in range(3)))
            for Lp in Lps:
                worst = max(worst, float(abs(divQ + J * mpmath.mpf(Lp) * (Y - fp(*v)) + fq(*v, mpmath.mpf(Lp)))))
    return worst
