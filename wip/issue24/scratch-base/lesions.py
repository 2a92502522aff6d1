"""Lesion scenes (scratch reconstruction of the other engineer's module as read at 15:55, for testing
fem3d only; see the original for the full docstrings)."""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .errors import ValidationError
from .scene import Scales, Scene, _finite

__all__ = ["Lesion", "LesionScene", "FieldForcing", "ValidationError"]


@dataclass(frozen=True)
class FieldForcing:
    mass: Optional[Callable] = None
    momentum: Optional[Callable] = None
    u_outer: Optional[Callable] = None
    p_outer: Optional[Callable] = None
    name: str = "manufactured"

    def __post_init__(self):
        for k in ("mass", "momentum", "u_outer", "p_outer"):
            v = getattr(self, k)
            if v is not None and not callable(v):
                raise ValidationError(f"forcing.{k} must be a callable of Cartesian points X (..., 3) or None, "
                                      f"got {type(v).__name__}")

    @staticmethod
    def _scalar(fn, X, *args):
        X = np.asarray(X, dtype=float)
        z = np.zeros(X.shape[:-1])
        return z if fn is None else np.asarray(fn(X, *args), dtype=float) + z

    @staticmethod
    def _vector(fn, X):
        X = np.asarray(X, dtype=float)
        z = np.zeros(X.shape)
        return z if fn is None else np.asarray(fn(X), dtype=float) + z

    def q(self, X, Lp):
        return self._scalar(self.mass, X, Lp)

    def b(self, X):
        return self._vector(self.momentum, X)

    def u_out(self, X):
        return self._vector(self.u_outer, X)

    def p_out(self, X):
        return self._scalar(self.p_outer, X)

    def scaled(self, theta: float) -> "FieldForcing":
        s = lambda fn: None if fn is None else (lambda *a, fn=fn: theta * np.asarray(fn(*a)))
        return FieldForcing(mass=s(self.mass), momentum=s(self.momentum), u_outer=s(self.u_outer),
                            p_outer=s(self.p_outer), name=self.name)


_NO_FORCING = FieldForcing(name="none")


def _positive(name, v):
    v = _finite(name, v)
    if not (0.0 < v < math.inf):
        raise ValidationError(f"{name} must be finite and > 0, got {v}")
    return v


def _permeability(name, v):
    if v is None:
        raise ValidationError(f"{name} must be given (a finite number >= 0)")
    v = _finite(name, v)
    if not (0.0 <= v < math.inf):
        raise ValidationError(f"{name} must be finite and >= 0, got {v}")
    return v


def _triple(name, v):
    try:
        vals = tuple(np.asarray(v, dtype=float).ravel().tolist())
    except (TypeError, ValueError):
        raise ValidationError(f"{name} must be three real numbers, got {v!r}") from None
    if len(vals) != 3:
        raise ValidationError(f"{name} must be three numbers (x, y, z), got {v!r}")
    for c in vals:
        if not math.isfinite(c):
            raise ValidationError(f"{name} must be three finite numbers, got {v!r}")
    return vals


@dataclass(frozen=True)
class Lesion:
    centre: tuple = (0.0, 0.0, 0.0)
    radius: Optional[float] = None
    Lp: Optional[float] = None
    name: str = ""
    radii: Optional[tuple] = None

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)
        set_("centre", _triple("lesion centre", self.centre))
        if (self.radius is None) == (self.radii is None):
            raise ValidationError("a lesion needs exactly one of radius (sphere) or radii (ellipsoid semi-axes)")
        if self.radius is not None:
            set_("radius", _positive("lesion radius a", self.radius))
        else:
            r = _triple("lesion radii (semi-axes)", self.radii)
            for c in r:
                if not c > 0.0:
                    raise ValidationError(f"lesion radii (semi-axes) must be > 0, got {self.radii!r}")
            set_("radii", r)
        set_("Lp", _permeability("lesion Lp", self.Lp))

    @property
    def semi_axes(self) -> tuple:
        return (self.radius,) * 3 if self.radius is not None else self.radii

    @property
    def is_sphere(self) -> bool:
        a = self.semi_axes
        return a[0] == a[1] == a[2]

    @property
    def on_axis(self) -> bool:
        c, a = self.centre, self.semi_axes
        return c[0] == 0.0 and c[1] == 0.0 and a[0] == a[1]

    def level(self, X):
        X = np.asarray(X, dtype=float)
        return np.sum(((X - np.array(self.centre)) / np.array(self.semi_axes)) ** 2, axis=-1)

    def contains(self, X):
        return self.level(X) <= 1.0

    def max_distance_from_origin(self) -> float:
        c, a = np.array(self.centre), np.array(self.semi_axes)
        w = np.random.default_rng(0).normal(size=(20000, 3))
        w /= np.linalg.norm(w, axis=1)[:, None]
        return float(np.max(np.linalg.norm(c + a * w, axis=1)))

    def params(self) -> dict:
        d = {"name": self.name, "centre": list(self.centre), "Lp": self.Lp}
        if self.radius is not None:
            d["radius"] = self.radius
        else:
            d["radii"] = list(self.radii)
        return d


@dataclass(frozen=True)
class LesionScene:
    name: str = "lesion"
    kinematics: str = "finite"
    regime: str = "steady"
    Lp_tissue: float = 0.1
    lesions: tuple = ()
    Y: float = 1.0
    gamma: float = 1.0
    lam: float = 0.5
    mu: float = 0.25
    t_end: Optional[float] = None
    forcing: Optional[FieldForcing] = field(default=None, compare=False)
    mesh: Optional[str] = None
    regions: tuple = ()

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)
        base = Scene(name=str(self.name), kinematics=self.kinematics, regime=self.regime, Lp=(1.0,), Y=self.Y,
                     gamma=self.gamma, lam=self.lam, mu=self.mu, t_end=self.t_end)
        for k in ("Y", "gamma", "lam", "mu", "t_end"):
            set_(k, getattr(base, k))
        set_("Lp_tissue", _permeability("Lp_tissue", self.Lp_tissue))
        lesions = self.lesions
        if isinstance(lesions, Lesion):
            lesions = (lesions,)
        lesions = tuple(L if isinstance(L, Lesion) else Lesion(**L) for L in lesions)
        for i, L in enumerate(lesions):
            if not L.max_distance_from_origin() < 1.0:
                raise ValidationError(f"lesion {i} must lie strictly inside the unit ball")
        set_("lesions", lesions)
        if self.mesh is not None:
            if lesions:
                raise ValidationError("give lesions or a mesh with tagged regions, not both")
            regions = []
            for r in self.regions:
                name, Lp = r
                regions.append((name, _permeability(f"Lp of region {name!r}", Lp)))
            if not regions:
                raise ValidationError("a mesh scene needs regions: (name, Lp) for every tagged region of the mesh")
            set_("regions", tuple(regions))
        elif self.regions:
            raise ValidationError("regions (name, Lp) need a mesh file (mesh=...) whose regions they name")

    @classmethod
    def off_centre(cls, a, d, Lp_lesion, Lp_tissue, **kw) -> "LesionScene":
        kw.setdefault("name", f"off-centre a={a:g} d={d:g}")
        return cls(Lp_tissue=Lp_tissue, lesions=(Lesion(centre=(0.0, 0.0, d), radius=a, Lp=Lp_lesion,
                                                        name="lesion"),), **kw)

    @property
    def geometry(self) -> str:
        if self.mesh is not None:
            return "3d"
        return "axisymmetric" if all(L.on_axis for L in self.lesions) else "3d"

    @property
    def symmetric_in_z(self) -> bool:
        return self.mesh is None and all(L.centre[2] == 0.0 for L in self.lesions)

    def radial(self) -> Optional[Scene]:
        if self.mesh is not None or self.forcing is not None or len(self.lesions) > 1:
            return None
        kw = dict(name=self.name, kinematics=self.kinematics, regime=self.regime, Y=self.Y, gamma=self.gamma,
                  lam=self.lam, mu=self.mu, t_end=self.t_end)
        if not self.lesions:
            return Scene(Lp=(self.Lp_tissue,), **kw)
        L = self.lesions[0]
        if not (L.is_sphere and L.centre == (0.0, 0.0, 0.0)):
            return None
        return Scene(edges=(L.radius,), Lp=(L.Lp, self.Lp_tissue), **kw)

    def lp_at(self, X):
        X = np.asarray(X, dtype=float)
        out = np.full(X.shape[:-1], self.Lp_tissue)
        for L in self.lesions:
            out = np.where(L.contains(X), L.Lp, out)
        return out

    @property
    def M(self) -> float:
        return self.lam + 2.0 * self.mu

    @property
    def forced(self) -> bool:
        return self.forcing is not None

    @property
    def terms(self) -> FieldForcing:
        return self.forcing if self.forcing is not None else _NO_FORCING

    def replace(self, **changes) -> "LesionScene":
        return dataclasses.replace(self, **changes)

    def loaded(self, theta: float) -> "LesionScene":
        if theta == 1.0:
            return self
        fo = None if self.forcing is None else self.forcing.scaled(theta)
        return dataclasses.replace(self, Y=theta * self.Y, forcing=fo)
