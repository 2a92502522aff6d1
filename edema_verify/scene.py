"""The problem specification shared by every backend.

A :class:`Scene` is a frozen, validated description of one dimensionless
problem (MODEL.md): kinematics (``finite`` | ``small``), regime (``steady`` |
``dynamic``), a piecewise-constant capillary permeability Lp̄ on layers
``0 = R_0 < R_1 < ... < R_n = 1``, the driving pressure Ȳ, the boundary
permeability Γ̄ ∈ [0, ∞], the Lamé pair (λ̄, μ̄), a time span for dynamic
scenes and an optional manufactured :class:`Forcing`.

The residual convention, used by every backend, is (m̂, Ĵ, ĉ from
``physics.fluid_coefficients``):

    mass      (R² m̂ p′)′ + R² Ĵ Lp (Y − p) + R² q(R, Lp, t) = R² Ĵ ∂t e   (steady: 0)
    momentum  (R² S_RR)′ − 2R S_ΘΘ − R² ĉ p′ + R² b(R, t) = 0
    R = 1     u = u_outer,  −p′/f′ = Γ (p − p_outer)   (Γ = ∞: p = p_outer)
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .errors import ValidationError

__all__ = ["Scene", "Forcing", "ValidationError", "named_scene", "SCENES",
           "from_dimensional", "Scales", "apply_settings"]


@dataclass(frozen=True)
class Forcing:
    """Manufactured forcing terms (see the module docstring for where they enter).

    ``mass(R, Lp, t)`` is an extra volumetric source per reference volume (it may
    depend on the layer's Lp so it can absorb an Lp jump); ``momentum(R, t)`` is a
    body force per reference volume; ``u_outer`` and ``p_outer`` are the outer
    boundary data. Callables must accept numpy arrays.
    """
    mass: Optional[Callable] = None
    momentum: Optional[Callable] = None
    u_outer: float = 0.0
    p_outer: float = 0.0
    name: str = "manufactured"
    mass_rate: Optional[Callable] = None      # ∂t of ``mass`` (dynamic scenes: keeps the hidden constraint)
    p_initial: Optional[Callable] = None      # p(R, 0) of a dynamic scene (default: the consistent uniform state)

    def q(self, R, Lp, t=0.0):
        """The mass source at R (layer permeability Lp, time t); zero without one."""
        R = np.asarray(R, dtype=float)
        return np.zeros_like(R) if self.mass is None else np.asarray(self.mass(R, Lp, t)) + 0 * R

    def q_rate(self, R, Lp, t=0.0):
        """∂t of the mass source."""
        R = np.asarray(R, dtype=float)
        return np.zeros_like(R) if self.mass_rate is None else np.asarray(self.mass_rate(R, Lp, t)) + 0 * R

    def b(self, R, t=0.0):
        """The body force at R; zero without one."""
        R = np.asarray(R, dtype=float)
        return np.zeros_like(R) if self.momentum is None else np.asarray(self.momentum(R, t)) + 0 * R

    def scaled(self, theta: float) -> "Forcing":
        """Every term multiplied by θ (load continuation)."""
        m, b, mr, p0 = self.mass, self.momentum, self.mass_rate, self.p_initial
        return Forcing(mass=None if m is None else (lambda R, Lp, t, m=m: theta * m(R, Lp, t)),
                       momentum=None if b is None else (lambda R, t, b=b: theta * b(R, t)),
                       u_outer=theta * self.u_outer, p_outer=theta * self.p_outer, name=self.name,
                       mass_rate=None if mr is None else (lambda R, Lp, t, mr=mr: theta * mr(R, Lp, t)),
                       p_initial=None if p0 is None else (lambda R, p0=p0: theta * p0(R)))


class SceneLoads:
    """What every scene (radial :class:`Scene`, :class:`~edema_verify.lesions.LesionScene`) derives
    from its fields ``lam, mu, Y, forcing``; ``_none`` is the class's zero forcing."""

    @property
    def M(self) -> float:
        """P-wave modulus λ̄ + 2μ̄ (= 1 with the paper's scaling)."""
        return self.lam + 2.0 * self.mu

    @property
    def forced(self) -> bool:
        """Does the scene carry manufactured forcing?"""
        return self.forcing is not None

    @property
    def terms(self):
        """The manufactured forcing terms, or the zero forcing (so residuals need no branch)."""
        return self.forcing if self.forcing is not None else self._none

    def replace(self, **changes):
        """A validated copy with some fields changed."""
        return dataclasses.replace(self, **changes)

    def loaded(self, theta: float):
        """The same scene with every load (Ȳ and the forcing) scaled by θ: the continuation path."""
        if theta == 1.0:
            return self
        fo = None if self.forcing is None else self.forcing.scaled(theta)
        return dataclasses.replace(self, Y=theta * self.Y, forcing=fo)


def _finite(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValidationError(f"{name} must be a real number, got {value!r}") from None
    if math.isnan(v):
        raise ValidationError(f"{name} must be a finite number, got NaN")
    return v


@dataclass(frozen=True)
class Scene(SceneLoads):
    """One dimensionless problem (MODEL.md), validated on construction and frozen.

    Parameters
    ----------
    name : str
        A label for records.
    kinematics : {"finite", "small"}
        Neo-Hookean finite strain or linear small strain.
    regime : {"steady", "dynamic"}
        Steady state, or the time-dependent problem of Appendix A (small strain).
    edges : tuple of float
        Layer interfaces R_d, strictly increasing in (0, 1) (the damage radius first).
    Lp : tuple of float
        Capillary permeability Lp̄ ≥ 0 per layer, innermost first (len(edges) + 1 values).
    Y : float
        Driving pressure Ȳ.
    gamma : float
        Boundary permeability Γ̄ ∈ [0, ∞] (∞: p(1) = 0).
    lam, mu : float
        Lamé pair λ̄, μ̄ (μ̄ > 0, bulk modulus λ̄ + 2μ̄/3 > 0).
    t_end : float, optional
        End time of a dynamic scene (default 5).
    forcing : Forcing, optional
        Manufactured forcing terms.

    Raises
    ------
    ValidationError
        Naming the parameter and its allowed range.

    >>> sc = Scene(kinematics="small", edges=(0.2,), Lp=(10.0, 0.1), gamma=float("inf"))
    >>> sc.n_layers, sc.M, sc.params()["gamma"]
    (2, 1.0, 'inf')
    >>> Scene(mu=-1.0)
    Traceback (most recent call last):
    ...
    edema_verify.errors.ValidationError: mu must be finite and > 0, got -1.0
    """
    name: str = "custom"
    kinematics: str = "finite"
    regime: str = "steady"
    edges: tuple = ()                 # interior interfaces R_d, strictly increasing in (0, 1)
    Lp: tuple = (1.0,)                # one value per layer, len(edges) + 1
    Y: float = 1.0
    gamma: float = 1.0
    lam: float = 0.5
    mu: float = 0.25
    t_end: Optional[float] = None
    forcing: Optional[Forcing] = field(default=None, compare=False)

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)
        if self.kinematics not in ("finite", "small"):
            raise ValidationError(f"kinematics must be 'finite' or 'small', got {self.kinematics!r}")
        if self.regime not in ("steady", "dynamic"):
            raise ValidationError(f"regime must be 'steady' or 'dynamic', got {self.regime!r}")
        edges = tuple(_finite("R_damage", e) for e in np.atleast_1d(self.edges)) if len(np.atleast_1d(self.edges)) else ()
        Lp = tuple(_finite("Lp", v) for v in np.atleast_1d(self.Lp))
        for e in edges:
            if not (0.0 < e < 1.0):
                raise ValidationError(f"R_damage must satisfy 0 < R_damage < 1, got {e}")
        if any(b <= a for a, b in zip(edges, edges[1:])):
            raise ValidationError(f"R_damage (layer interfaces) must be strictly increasing, got {edges}")
        if len(Lp) != len(edges) + 1:
            raise ValidationError(f"Lp needs one value per layer ({len(edges) + 1}), got {len(Lp)}")
        for v in Lp:
            if not (v >= 0.0 and math.isfinite(v)):
                raise ValidationError(f"Lp must be finite and >= 0, got {v}")
        set_("edges", edges)
        set_("Lp", Lp)
        Y = _finite("Y", self.Y)
        if not math.isfinite(Y):
            raise ValidationError(f"Y must be finite, got {Y}")
        set_("Y", Y)
        g = _finite("gamma", self.gamma)
        if not g >= 0.0:
            raise ValidationError(f"gamma must be in [0, inf], got {g}")
        set_("gamma", g)
        lam, mu = _finite("lam", self.lam), _finite("mu", self.mu)
        if not (math.isfinite(mu) and mu > 0.0):
            raise ValidationError(f"mu must be finite and > 0, got {mu}")
        if not math.isfinite(lam):
            raise ValidationError(f"lam must be finite, got {lam}")
        if not lam + 2.0 * mu / 3.0 > 0.0:
            raise ValidationError(f"bulk modulus lam + 2*mu/3 must be > 0, got {lam + 2 * mu / 3}")
        if not math.isfinite(lam + 2.0 * mu):
            raise ValidationError(f"lam + 2*mu must be finite (the P-wave modulus overflows), got lam = {lam}, mu = {mu}")
        set_("lam", lam)
        set_("mu", mu)
        if self.regime == "dynamic":
            t_end = 5.0 if self.t_end is None else _finite("t_end", self.t_end)
            if not (0.0 < t_end < math.inf):
                raise ValidationError(f"t_end must be finite and > 0, got {t_end}")
            set_("t_end", t_end)
        if g == 0.0 and all(v == 0.0 for v in Lp) and self.forcing is None:
            raise ValidationError("Lp = 0 everywhere with gamma = 0 leaves p undetermined: "
                                  "need Lp > 0 in some layer or gamma > 0")

    # ---- geometry -------------------------------------------------------
    @property
    def bounds(self) -> np.ndarray:
        """Layer end points 0 = R_0 < ... < R_n = 1."""
        return np.array((0.0,) + self.edges + (1.0,))

    @property
    def layers(self):
        """[(R_start, R_end, Lp̄)] per layer, innermost first."""
        b = self.bounds
        return [(float(b[i]), float(b[i + 1]), self.Lp[i]) for i in range(len(self.Lp))]

    @property
    def n_layers(self) -> int:
        """Number of layers."""
        return len(self.Lp)

    def lp_at(self, R, side: str = "right"):
        """Lp(R); at an interface the value on ``side`` ('left' or 'right')."""
        R = np.asarray(R, dtype=float)
        idx = np.searchsorted(np.array(self.edges), R, side="right" if side == "right" else "left")
        return np.asarray(self.Lp)[idx]

    def params(self) -> dict:
        """JSON-ready parameters (``gamma = inf`` is written as the string 'inf')."""
        d = {"kinematics": self.kinematics, "regime": self.regime,
             "R_damage": list(self.edges), "Lp": list(self.Lp), "Y": self.Y,
             "gamma": "inf" if math.isinf(self.gamma) else self.gamma,
             "lam": self.lam, "mu": self.mu}
        if self.regime == "dynamic":
            d["t_end"] = self.t_end
        if self.forcing is not None:
            d["forcing"] = self.forcing.name
        return d


_NO_FORCING = Forcing(name="none")
Scene._none = _NO_FORCING

SCENES = {
    "fig3": dict(name="fig3", kinematics="finite", regime="steady", edges=(0.2,), Lp=(10.0, 0.1),
                 Y=1.0, gamma=1.0, lam=0.5, mu=0.25),
    "fig5": dict(name="fig5", kinematics="small", regime="dynamic", edges=(), Lp=(1.0,),
                 Y=1.0, gamma=math.inf, lam=0.5, mu=0.25, t_end=5.0),
}

_KEYS = ("Lp_damaged", "Lp_healthy", "R_damage", "Lp", "Y", "gamma", "lam", "mu", "kinematics", "regime", "t_end")
#: --set key -> (test, allowed range), checked on the value as the user typed it
_RANGES = {
    "Lp_damaged": (lambda v: 0.0 <= v < math.inf, "a finite number >= 0 (capillary permeability Lp̄ of the damaged core)"),
    "Lp_healthy": (lambda v: 0.0 <= v < math.inf, "a finite number >= 0 (Lp̄ outside the damage)"),
    "Lp": (lambda v: 0.0 <= v < math.inf, "a finite number >= 0 (constant Lp̄)"),
    "R_damage": (lambda v: 0.0 < v < 1.0, "a number in (0, 1) (damage radius over tissue radius)"),
    "Y": (lambda v: math.isfinite(v), "a finite number (driving pressure Ȳ)"),
    "gamma": (lambda v: v >= 0.0, "a number in [0, inf] (boundary permeability Γ̄; 'inf' allowed)"),
    "lam": (lambda v: math.isfinite(v), "a finite number (λ̄, with λ̄ + 2μ̄/3 > 0)"),
    "mu": (lambda v: 0.0 < v < math.inf, "a finite number > 0 (shear modulus μ̄)"),
    "t_end": (lambda v: 0.0 < v < math.inf, "a finite number > 0 (end time, dynamic scenes)"),
}


def _parse_number(key, text):
    if isinstance(text, (int, float)) and not isinstance(text, bool):
        return float(text)
    t = str(text).strip().lower()
    if t in ("inf", "+inf", "infinity"):
        return math.inf
    try:
        return float(t)
    except ValueError:
        raise ValidationError(f"{key} must be a number, got {text!r}") from None


def check_setting(key, val):
    """The value of one ``--set`` key, checked against that key's allowed range."""
    if key not in _KEYS:
        raise ValidationError(f"unknown --set key {key!r}; allowed: {', '.join(_KEYS)}")
    if key in ("kinematics", "regime"):
        v = str(val).strip()
        allowed = ("finite", "small") if key == "kinematics" else ("steady", "dynamic")
        if v not in allowed:
            raise ValidationError(f"{key} must be {' or '.join(allowed)}, got {val!r}")
        return v
    v = _parse_number(key, val)
    ok, what = _RANGES[key]
    if math.isnan(v) or not ok(v):
        raise ValidationError(f"{key} must be {what}, got {val!r}")
    return v


def apply_settings(base: dict, settings: dict) -> dict:
    """Apply INTERFACE.md ``--set KEY=VALUE`` settings to scene keyword arguments
    (each value is checked under the key the user typed)."""
    kw = dict(base)
    for key, val in settings.items():
        v = check_setting(key, val)
        if key in ("kinematics", "regime"):
            kw[key] = v
        elif key == "Lp":
            kw["edges"], kw["Lp"] = (), (v,)
        elif key in ("Lp_damaged", "Lp_healthy"):
            if len(kw["Lp"]) < 2:
                kw["edges"], kw["Lp"] = (0.2,), (kw["Lp"][0], kw["Lp"][0])
            Lp = list(kw["Lp"])
            Lp[0 if key == "Lp_damaged" else -1] = v
            kw["Lp"] = tuple(Lp)
        elif key == "R_damage":
            if len(kw["Lp"]) != 2:
                kw["Lp"] = (kw["Lp"][0], kw["Lp"][-1])
            kw["edges"] = (v,)
        else:
            kw[key] = v
    return kw


def named_scene(name: str, **settings) -> Scene:
    """A named scene (INTERFACE.md) with optional ``--set`` style overrides."""
    if name not in SCENES:
        raise ValidationError(f"scene must be one of {', '.join(SCENES)}, got {name!r}")
    return Scene(**apply_settings(SCENES[name], settings))


@dataclass(frozen=True)
class Scales:
    """Dimensional scales of (3.1)-(3.4): lengths in m, pressures in Pa, times in s."""
    length: float
    pressure: float
    time: float


def from_dimensional(*, H, K, mu_s, lam_s, Y, Lp, Gamma, R_damage=(), kinematics="finite",
                     regime="steady", t_end=None, name="dimensional"):
    """Scene from SI inputs (Table 2) via the scaling (3.1)-(3.4).

    H [m], K [m² Pa⁻¹ s⁻¹], μ_s, λ_s, Y [Pa], Lp per layer [Pa⁻¹ s⁻¹], Γ [m Pa⁻¹ s⁻¹],
    R_damage [m] (interfaces), t_end [s]. Returns ``(scene, Scales)``.
    """
    for nm, v in (("H", H), ("K", K)):
        if not (_finite(nm, v) > 0 and math.isfinite(v)):
            raise ValidationError(f"{nm} must be finite and > 0, got {v}")
    P = _finite("lam_s", lam_s) + 2.0 * _finite("mu_s", mu_s)
    if not P > 0:
        raise ValidationError(f"lam_s + 2 mu_s must be > 0, got {P}")
    T = H * H / (K * P)
    edges = tuple(_finite("R_damage", r) / H for r in np.atleast_1d(R_damage)) if len(np.atleast_1d(R_damage)) else ()
    scene = Scene(name=name, kinematics=kinematics, regime=regime, edges=edges,
                  Lp=tuple(_finite("Lp", v) * H * H / K for v in np.atleast_1d(Lp)),
                  Y=_finite("Y", Y) / P, gamma=_finite("Gamma", Gamma) * H / K,
                  lam=lam_s / P, mu=mu_s / P, t_end=None if t_end is None else t_end / T)
    return scene, Scales(length=H, pressure=P, time=T)
