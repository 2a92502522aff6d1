"""The manufactured cases: smooth chosen fields, forcing derived by sympy.

Fields respect the structure (u odd, p even, so regular at R = 0), have
inhomogeneous boundary data, and J is noticeably away from 1 in the finite
cases (J from about 1.3 at the centre to about 0.86 at R = 1). The ``*-jump``
cases keep smooth fields across an Lp jump; the forcing absorbs the jump
(q depends on the layer's Lp).
"""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
import sympy as sp

from edema_verify.scene import Forcing, Scene

from . import symbolic
from .symbolic import R, T


@dataclass(frozen=True)
class Case:
    name: str
    scene: Scene
    u: object           # sympy expressions
    p: object

    @functools.cached_property
    def _exact(self):
        fu, fp = (sp.lambdify(R, e, "numpy") for e in (self.u, self.p))
        dfu, dfp = (sp.lambdify(R, sp.diff(e, R), "numpy") for e in (self.u, self.p))
        return fu, fp, dfu, dfp

    def exact(self, Rv):
        """dict u, du, p, dp of the manufactured solution."""
        Rv = np.asarray(Rv, dtype=float)
        fu, fp, dfu, dfp = self._exact
        z = 0.0 * Rv
        return {"u": fu(Rv) + z, "p": fp(Rv) + z, "du": dfu(Rv) + z, "dp": dfp(Rv) + z}


U_FIN = sp.Rational(3, 20) * R - sp.Rational(1, 4) * R ** 3 + sp.Rational(1, 20) * R ** 5
P_FIN = sp.Rational(1, 2) + sp.Rational(3, 10) * sp.cos(2 * R) - sp.Rational(1, 10) * R ** 2
U_SMALL = sp.Rational(1, 50) * R * (1 - R ** 2) + sp.Rational(1, 100) * R ** 3
P_SMALL = sp.Rational(2, 5) * sp.cos(sp.pi * R / 2) + sp.Rational(1, 10) * R ** 4

SPECS = {
    # name: (kinematics, edges, Lp, gamma, u, p)
    "finite-smooth": ("finite", (), (2.0,), 1.5, U_FIN, P_FIN),
    "finite-jump": ("finite", (0.2,), (10.0, 0.1), math.inf, U_FIN, P_FIN),
    "small-smooth": ("small", (), (3.0,), 0.7, U_SMALL, P_SMALL),
    "small-jump": ("small", (0.2,), (10.0, 0.1), 2.0, U_SMALL, P_SMALL),
}
LAM, MU, Y = 0.5, 0.25, 1.0


def _steady_case(name, kin, edges, Lp, G, u, p, lam=LAM, mu=MU, Yv=Y) -> Case:
    q, b, _ = symbolic.forcing_expressions(u, p, kin, lam, mu, Yv)
    u1, p_out = symbolic.boundary_data(u, p, kin, G)
    mass, mom = symbolic.lambdify_forcing(q, b)
    fo = Forcing(mass=mass, momentum=mom, u_outer=u1, p_outer=p_out, name=name)
    sc = Scene(name=name, kinematics=kin, regime="steady", edges=edges, Lp=Lp, Y=Yv, gamma=G,
               lam=lam, mu=mu, forcing=fo)
    return Case(name=name, scene=sc, u=u, p=p)


@functools.lru_cache(maxsize=None)
def case(name: str) -> Case:
    """Build (and cache) a manufactured case; sympy runs only here."""
    from edema_verify.scene import ValidationError
    if name not in SPECS:
        raise ValidationError(f"manufactured case must be one of {', '.join(SPECS)}, got {name!r}")
    kin, edges, Lp, G, u, p = SPECS[name]
    return _steady_case(name, kin, edges, Lp, G, u, p)


def case_for_scene(scene) -> Case:
    """A steady manufactured case on a scene's layering, kinematics, Lamé pair and Ȳ (the
    fields of the ``finite-*`` / ``small-*`` cases; Γ̄ as the scene's, 1 where it is 0, since
    a Robin condition with Γ̄ = 0 fixes p′(1) = 0 only)."""
    kin = scene.kinematics
    u, p = (U_FIN, P_FIN) if kin == "finite" else (U_SMALL, P_SMALL)
    G = scene.gamma if scene.gamma > 0 else 1.0
    return _steady_case(f"manufactured on {scene.name}", kin, scene.edges, scene.Lp, G, u, p, scene.lam, scene.mu,
                        scene.Y)


def names():
    return list(SPECS)


def case_kinematics(name: str) -> str:
    return SPECS[name][0]


# ---- dynamic small-strain cases -------------------------------------------------
@dataclass(frozen=True)
class DynamicCase:
    name: str
    scene: Scene
    u: object           # sympy expressions in R and t
    p: object

    @functools.cached_property
    def _exact(self):
        return tuple(symbolic.lambdify_dynamic(e) for e in
                     (self.u, self.p, sp.diff(self.u, R), sp.diff(self.p, R)))

    def exact(self, Rv, t):
        """dict u, du, p, dp of shape (len(t), len(R))."""
        Rv = np.atleast_1d(np.asarray(Rv, dtype=float))
        tv = np.atleast_1d(np.asarray(t, dtype=float))
        fu, fp, dfu, dfp = self._exact
        out = {k: np.array([f(Rv, 0.0, ti) + 0 * Rv for ti in tv]) for k, f in
               (("u", fu), ("p", fp), ("du", dfu), ("dp", dfp))}
        return out


# p satisfies the homogeneous outer condition (Γ = ∞: p(1) = 0; Γ = 2: −p′(1) = 2 p(1)),
# varies in time on the scale of t_end and is not separable in R and t.
P_DIR = (sp.cos(sp.pi * R / 2) * (sp.Rational(2, 5) + sp.Rational(3, 10) * sp.sin(3 * T))
         + sp.Rational(1, 10) * (1 - R ** 4) * sp.exp(-T))
P_ROB = ((1 - R ** 2 / 2) * (sp.Rational(2, 5) + sp.Rational(3, 10) * sp.sin(3 * T))
         + sp.Rational(1, 20) * (R ** 4 - 3) * sp.exp(-T))

DYNAMIC_SPECS = {
    # name: (edges, Lp, gamma, p)
    "dynamic-dirichlet": ((), (2.0,), math.inf, P_DIR),
    "dynamic-robin-jump": ((0.2,), (10.0, 0.1), 2.0, P_ROB),
}
T_END = 1.0


def _dynamic_case(name, edges, Lp, G, p, lam=LAM, mu=MU, Yv=Y, t_end=T_END) -> DynamicCase:
    u, _ = symbolic.dynamic_fields(p, lam, mu)
    q, qdot = symbolic.dynamic_forcing(p, lam, mu, Yv)
    fp0 = sp.lambdify(R, p.subs(T, 0), "numpy")
    fo = Forcing(mass=symbolic.lambdify_dynamic(q), mass_rate=symbolic.lambdify_dynamic(qdot),
                 p_initial=lambda Rv: fp0(np.asarray(Rv, dtype=float)) + 0.0 * np.asarray(Rv, dtype=float),
                 name=name)
    sc = Scene(name=name, kinematics="small", regime="dynamic", edges=edges, Lp=Lp, Y=Yv, gamma=G,
               lam=lam, mu=mu, t_end=t_end, forcing=fo)
    return DynamicCase(name=name, scene=sc, u=u, p=p)


@functools.lru_cache(maxsize=None)
def dynamic_case(name: str) -> DynamicCase:
    from edema_verify.scene import ValidationError
    if name not in DYNAMIC_SPECS:
        raise ValidationError(f"dynamic manufactured case must be one of {', '.join(DYNAMIC_SPECS)}, got {name!r}")
    edges, Lp, G, p = DYNAMIC_SPECS[name]
    return _dynamic_case(name, edges, Lp, G, p)


def robin_pressure(G):
    """A p(R, t) with −p′(1) = Γ̄ p(1) at every t (the homogeneous outer condition a dynamic
    MOL case needs): (1 − αR²)(2/5 + 3/10 sin 3t) + (R⁴ − β)e^{−t}/20, α = Γ̄/(2 + Γ̄), β = 1 + 4/Γ̄."""
    G = sp.nsimplify(G)
    alpha, beta = G / (2 + G), 1 + 4 / G
    return ((1 - alpha * R ** 2) * (sp.Rational(2, 5) + sp.Rational(3, 10) * sp.sin(3 * T))
            + sp.Rational(1, 20) * (R ** 4 - beta) * sp.exp(-T))


def dynamic_case_for_scene(scene) -> DynamicCase:
    """A dynamic manufactured case on a scene's layering and parameters (small strain;
    Γ̄ = ∞: the ``dynamic-dirichlet`` pressure, else :func:`robin_pressure`; Γ̄ = 0 → 1)."""
    import math
    G = scene.gamma if scene.gamma > 0 else 1.0
    p = P_DIR if math.isinf(G) else robin_pressure(G)
    return _dynamic_case(f"manufactured on {scene.name}", scene.edges, scene.Lp, G, p, scene.lam, scene.mu,
                         scene.Y, t_end=T_END)


def dynamic_names():
    return list(DYNAMIC_SPECS)
