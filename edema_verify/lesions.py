"""Lesion scenes: the unit ball with lesions of their own capillary permeability.

A :class:`LesionScene` is the counterpart of the radial :class:`~edema_verify.scene.Scene`
for geometry beyond the sphere: the reference configuration is the unit ball
|X| < 1, Lp̄ is ``Lp_tissue`` outside every lesion and the lesion's own value inside
it; Ȳ, Γ̄, λ̄, μ̄, the kinematics and the regime mean what they mean in the radial
Scene. A :class:`Lesion` is a sphere (``radius``) or an axis-aligned ellipsoid
(``radii``, semi-axes along x, y, z) with a centre anywhere strictly inside the
ball. A scene may instead name a user mesh (``mesh``, a gmsh/meshio file) whose
tagged ``regions`` carry Lp̄; that form is specified and validated here, not yet
solved by any backend.

The residual convention, used by every lesion backend (Lagrangian: X in the
reference ball, F = I + ∇u, J = det F, P the first Piola–Kirchhoff stress of
:mod:`edema_verify.physics3d`, N the outward unit normal of the reference sphere)::

    mass      ∇·(J F⁻¹F⁻ᵀ ∇p) + J Lp(X) (Y − p) + q(X, Lp) = 0
    momentum  ∇·(P − p J F⁻ᵀ) + b(X) = 0
    |X| = 1   u = u_outer(X),
              −(J F⁻¹F⁻ᵀ ∇p)·N = Γ J |F⁻ᵀN| (p − p_outer(X))   (Γ = ∞: p = p_outer)

Small strain: J F⁻¹F⁻ᵀ → I, J → 1, P − p J F⁻ᵀ → σ(ε) − p I with
σ = λ tr ε I + 2μ ε, J |F⁻ᵀN| → 1. In spherical symmetry (one lesion centred at
the origin, radial forcing) this is scene.py's radial convention divided by R²
(tests/test_axisym.py checks the reduction). q, b, u_outer, p_outer are the
callables of a :class:`FieldForcing` (manufactured solutions); without one they
are zero.
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np

from .errors import ValidationError
from .scene import Scales, Scene, SceneLoads, _finite, from_dimensional as _radial_from_dimensional

__all__ = ["Lesion", "LesionScene", "FieldForcing", "from_dimensional", "Scales", "ValidationError"]


@dataclass(frozen=True)
class FieldForcing:
    """Manufactured forcing of a lesion scene, callables on Cartesian points X (..., 3).

    ``mass(X, Lp)`` is a volumetric source per reference volume (it may depend on the
    local Lp so it can absorb an Lp jump), ``momentum(X)`` a body force (..., 3) per
    reference volume, ``u_outer(X)`` (..., 3) and ``p_outer(X)`` the data on |X| = 1
    (see the module docstring for where each enters). ``None`` means zero.
    """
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
        """Mass source at X (local permeability Lp)."""
        return self._scalar(self.mass, X, Lp)

    def b(self, X):
        """Body force at X, shape (..., 3)."""
        return self._vector(self.momentum, X)

    def u_out(self, X):
        """Outer displacement data at X, shape (..., 3)."""
        return self._vector(self.u_outer, X)

    def p_out(self, X):
        """Outer pressure data at X."""
        return self._scalar(self.p_outer, X)

    def scaled(self, theta: float) -> "FieldForcing":
        """Every term multiplied by θ (load continuation)."""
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
    """A lesion: a sphere of ``radius`` or an axis-aligned ellipsoid of semi-axes
    ``radii = (ax, ay, az)`` about ``centre = (x, y, z)``, with capillary permeability Lp̄.

    >>> Lesion(centre=(0, 0, 0.3), radius=0.2, Lp=10.0).semi_axes
    (0.2, 0.2, 0.2)
    >>> Lesion(centre=(0, 0, 0.3), radius=-0.2, Lp=10.0)
    Traceback (most recent call last):
    ...
    edema_verify.errors.ValidationError: lesion radius a must be finite and > 0, got -0.2
    """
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
        if not isinstance(self.name, str):
            raise ValidationError(f"lesion name must be a string, got {self.name!r}")

    @property
    def semi_axes(self) -> tuple:
        """(ax, ay, az); all equal for a sphere."""
        return (self.radius,) * 3 if self.radius is not None else self.radii

    @property
    def is_sphere(self) -> bool:
        a = self.semi_axes
        return a[0] == a[1] == a[2]

    @property
    def on_axis(self) -> bool:
        """Centred on the z axis and round about it (a sphere or a spheroid ax = ay)."""
        c, a = self.centre, self.semi_axes
        return c[0] == 0.0 and c[1] == 0.0 and a[0] == a[1]

    def level(self, X):
        """Σ ((X − c)_i / a_i)²: < 1 inside, 1 on the surface."""
        X = np.asarray(X, dtype=float)
        return np.sum(((X - np.array(self.centre)) / np.array(self.semi_axes)) ** 2, axis=-1)

    def contains(self, X):
        """Points of the closed lesion."""
        return self.level(X) <= 1.0

    def max_distance_from_origin(self) -> float:
        """max |X| over the lesion (exact: the extremal point of |c + diag(a) w| on |w| = 1)."""
        return _max_norm_on_ellipsoid(np.array(self.centre), np.array(self.semi_axes))

    def params(self) -> dict:
        d = {"name": self.name, "centre": list(self.centre), "Lp": self.Lp}
        if self.radius is not None:
            d["radius"] = self.radius
        else:
            d["radii"] = list(self.radii)
        return d


def _max_norm_on_ellipsoid(c, a) -> float:
    """max |c + a∘w| over |w| = 1 (a > 0): stationary points solve a(c + a∘w) = ν w, the
    maximum at the largest ν ≥ max a², found by bisection on Σ (a_i c_i)²/(ν − a_i²)² = 1."""
    if np.all(a == a[0]):
        return float(np.linalg.norm(c) + a[0])
    g = a * c
    top = float(np.max(a * a))
    k = np.isclose(a * a, top, rtol=0, atol=0)
    s = lambda nu: float(np.sum(g[~k] ** 2 / (nu - a[~k] ** 2) ** 2)) if np.any(~k) else 0.0
    if np.any(g[k] != 0.0) or s(top * (1 + 1e-15) + 1e-300) > 1.0:
        lo, hi = top, top + float(np.linalg.norm(g)) + 1.0
        f = lambda nu: float(np.sum(g ** 2 / (nu - a * a) ** 2)) - 1.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if (mid == top or f(mid) > 0) else (lo, mid)
        w = g / (hi - a * a)
    else:                                       # the hard case: w fills the top axis
        w = np.zeros_like(a)
        w[~k] = g[~k] / (top - a[~k] ** 2)
        w[np.flatnonzero(k)[0]] = math.sqrt(max(0.0, 1.0 - float(np.sum(w * w))))
    return float(np.linalg.norm(c + a * w))


def _ellipsoids_disjoint(A: Lesion, B: Lesion) -> bool:
    """Axis-aligned ellipsoids are disjoint iff min over s ∈ (0, 1) of
    K(s) = 1 − Σ δ_i² s(1 − s) / (s a_i² + (1 − s) b_i²) is negative (δ = c_B − c_A)."""
    d = np.array(B.centre) - np.array(A.centre)
    a2, b2 = np.array(A.semi_axes) ** 2, np.array(B.semi_axes) ** 2
    if A.is_sphere and B.is_sphere:
        return float(np.linalg.norm(d)) > A.semi_axes[0] + B.semi_axes[0]
    from scipy.optimize import minimize_scalar
    K = lambda s: 1.0 - float(np.sum(d * d * s * (1 - s) / (s * a2 + (1 - s) * b2)))
    grid = np.linspace(0.0, 1.0, 201)[1:-1]
    k = int(np.argmin([K(s) for s in grid]))
    r = minimize_scalar(K, bounds=(grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]), method="bounded",
                        options={"xatol": 1e-12})
    return min(r.fun, K(grid[k])) < 0.0


@dataclass(frozen=True)
class LesionScene(SceneLoads):
    """One dimensionless problem in the unit ball with lesions (module docstring), validated
    on construction and frozen.

    Parameters
    ----------
    name : str
    kinematics : {"finite", "small"}
    regime : {"steady", "dynamic"}
    Lp_tissue : float
        Lp̄ ≥ 0 outside every lesion.
    lesions : tuple of Lesion
        Disjoint, each strictly inside the ball.
    Y, gamma, lam, mu, t_end
        As in :class:`~edema_verify.scene.Scene` (Γ̄ ∈ [0, ∞], μ̄ > 0, λ̄ + 2μ̄/3 > 0).
    forcing : FieldForcing, optional
        Manufactured forcing.
    mesh : str, optional
        A user mesh file (gmsh ``.msh`` or any meshio format) whose tagged ``regions``
        set Lp̄ (then ``lesions`` must be empty). Validated here, not yet solved.
    regions : tuple of (name, Lp)
        Lp̄ per named region of ``mesh``.

    >>> sc = LesionScene.off_centre(a=0.2, d=0.5, Lp_lesion=10.0, Lp_tissue=0.1, kinematics="small")
    >>> sc.geometry, sc.radial() is None, float(sc.lp_at([0.0, 0.0, 0.5]))
    ('axisymmetric', True, 10.0)
    >>> LesionScene.off_centre(a=0.2, d=0.9, Lp_lesion=10.0, Lp_tissue=0.1)
    Traceback (most recent call last):
    ...
    edema_verify.errors.ValidationError: lesion 0 must lie strictly inside the unit ball: d + a must be < 1 (max |X| over the lesion), got 1.1
    """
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
        # kinematics, regime, Y, Γ̄, the Lamé pair and t_end are validated by the radial Scene's own rules
        base = Scene(name=str(self.name), kinematics=self.kinematics, regime=self.regime, Lp=(1.0,), Y=self.Y,
                     gamma=self.gamma, lam=self.lam, mu=self.mu, t_end=self.t_end)
        for k in ("Y", "gamma", "lam", "mu", "t_end"):
            set_(k, getattr(base, k))
        set_("Lp_tissue", _permeability("Lp_tissue", self.Lp_tissue))
        lesions = self.lesions
        if isinstance(lesions, Lesion):
            lesions = (lesions,)
        try:
            lesions = tuple(L if isinstance(L, Lesion) else Lesion(**L) for L in lesions)
        except TypeError as exc:
            raise ValidationError(f"lesions must be Lesion objects (or their keyword dicts): {exc}") from None
        for i, L in enumerate(lesions):
            r = L.max_distance_from_origin()
            if not r < 1.0:
                what = "d + a" if L.is_sphere else "the lesion's farthest point |X|"
                raise ValidationError(f"lesion {i} must lie strictly inside the unit ball: {what} must be < 1 "
                                      f"(max |X| over the lesion), got {r:.12g}")
        for i in range(len(lesions)):
            for j in range(i + 1, len(lesions)):
                if not _ellipsoids_disjoint(lesions[i], lesions[j]):
                    raise ValidationError(f"lesions must be disjoint: lesion {i} and lesion {j} overlap or touch")
        set_("lesions", lesions)
        if self.forcing is not None and not isinstance(self.forcing, FieldForcing):
            raise ValidationError(f"forcing must be a FieldForcing, got {type(self.forcing).__name__}")
        self._validate_mesh()
        Lps = [self.Lp_tissue] + [L.Lp for L in lesions] + [Lp for _, Lp in self.regions]
        if self.gamma == 0.0 and all(v == 0.0 for v in Lps) and self.forcing is None:
            raise ValidationError("Lp = 0 everywhere with gamma = 0 leaves p undetermined: "
                                  "need Lp > 0 somewhere or gamma > 0")

    def _validate_mesh(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)
        if self.mesh is None:
            if self.regions:
                raise ValidationError("regions (name, Lp) need a mesh file (mesh=...) whose regions they name")
            return
        if not (isinstance(self.mesh, str) and self.mesh.strip()):
            raise ValidationError(f"mesh must be a file name (str), got {self.mesh!r}")
        if self.lesions:
            raise ValidationError("give lesions or a mesh with tagged regions, not both")
        regions = []
        for r in self.regions:
            try:
                name, Lp = r
            except (TypeError, ValueError):
                raise ValidationError(f"regions must be (name, Lp) pairs, got {r!r}") from None
            if not (isinstance(name, str) and name):
                raise ValidationError(f"region name must be a non-empty string, got {name!r}")
            regions.append((name, _permeability(f"Lp of region {name!r}", Lp)))
        if not regions:
            raise ValidationError("a mesh scene needs regions: (name, Lp) for every tagged region of the mesh")
        names = [n for n, _ in regions]
        if len(set(names)) != len(names):
            raise ValidationError(f"region names must be unique, got {names}")
        set_("regions", tuple(regions))

    # ---- constructors ----------------------------------------------------
    @classmethod
    def off_centre(cls, a, d, Lp_lesion, Lp_tissue, **kw) -> "LesionScene":
        """One spherical lesion of radius a centred at (0, 0, d) (d ≥ 0, d + a < 1)."""
        a = _positive("a (lesion radius)", a)
        d = _finite("d (lesion centre distance)", d)
        if not (0.0 <= d < math.inf):
            raise ValidationError(f"d (lesion centre distance) must be finite and >= 0, got {d}")
        kw.setdefault("name", f"off-centre a={a:g} d={d:g}")
        return cls(Lp_tissue=Lp_tissue, lesions=(Lesion(centre=(0.0, 0.0, d), radius=a, Lp=Lp_lesion,
                                                        name="lesion"),), **kw)

    # ---- geometry ----------------------------------------------------------
    @property
    def geometry(self) -> str:
        """"axisymmetric" when every lesion is a sphere or spheroid centred on the z axis, else "3d"."""
        if self.mesh is not None:
            return "3d"
        return "axisymmetric" if all(L.on_axis for L in self.lesions) else "3d"

    @property
    def symmetric_in_z(self) -> bool:
        """Is the geometry mirror-symmetric about z = 0 (every lesion centred at z = 0)?"""
        return self.mesh is None and all(L.centre[2] == 0.0 for L in self.lesions)

    def radial(self) -> Optional[Scene]:
        """The equivalent radial Scene (no lesion, or one sphere centred at the origin, no
        forcing), else None (a field forcing is not known to be radial)."""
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
        """Lp̄ at Cartesian points X (..., 3); points of a (closed) lesion take the lesion's value."""
        if self.mesh is not None:
            raise ValidationError("lp_at(X) of a mesh scene is set by the mesh's tagged regions, not by points")
        X = np.asarray(X, dtype=float)
        if X.shape[-1:] != (3,):
            raise ValidationError(f"X must have shape (..., 3), got {X.shape}")
        out = np.full(X.shape[:-1], self.Lp_tissue)
        for L in self.lesions:
            out = np.where(L.contains(X), L.Lp, out)
        return out


    def params(self) -> dict:
        """JSON-ready parameters (``gamma = inf`` as the string 'inf')."""
        d = {"kinematics": self.kinematics, "regime": self.regime, "geometry": self.geometry,
             "Lp_tissue": self.Lp_tissue, "lesions": [L.params() for L in self.lesions], "Y": self.Y,
             "gamma": "inf" if math.isinf(self.gamma) else self.gamma, "lam": self.lam, "mu": self.mu}
        if self.regime == "dynamic":
            d["t_end"] = self.t_end
        if self.forcing is not None:
            d["forcing"] = self.forcing.name
        if self.mesh is not None:
            d["mesh"] = self.mesh
            d["regions"] = [[n, Lp] for n, Lp in self.regions]
        return d


def from_dimensional(*, H, K, mu_s, lam_s, Y, Lp_tissue, Gamma, a=None, d=0.0, Lp_lesion=None, lesions=(),
                     kinematics="finite", regime="steady", t_end=None, name="dimensional"):
    """LesionScene from SI inputs via the scaling (3.1)–(3.4) of scene.from_dimensional.

    One off-centre lesion: a, d [m] and Lp_lesion [Pa⁻¹ s⁻¹]; or ``lesions``, Lesion
    objects in SI (centre and radius/radii in m, Lp in Pa⁻¹ s⁻¹). Lengths are divided
    by H, permeabilities multiplied by H²/K. Returns ``(scene, Scales)``.
    """
    base, scales = _radial_from_dimensional(H=H, K=K, mu_s=mu_s, lam_s=lam_s, Y=Y, Lp=Lp_tissue, Gamma=Gamma,
                                            kinematics=kinematics, regime=regime, t_end=t_end, name=name)
    lp = lambda v: _permeability("Lp_lesion", v) * H * H / K
    if a is not None:
        if lesions:
            raise ValidationError("give a, d, Lp_lesion (one lesion) or lesions, not both")
        d = _finite("d (lesion centre distance, m)", d)
        if not d >= 0.0:
            raise ValidationError(f"d (lesion centre distance, m) must be >= 0, got {d}")
        lesions = (Lesion(centre=(0.0, 0.0, d / H), radius=_positive("a (lesion radius, m)", a) / H,
                          Lp=lp(Lp_lesion), name="lesion"),)
    else:
        lesions = tuple(dataclasses.replace(L, centre=tuple(c / H for c in L.centre),
                                            radius=None if L.radius is None else L.radius / H,
                                            radii=None if L.radii is None else tuple(r / H for r in L.radii),
                                            Lp=lp(L.Lp)) for L in lesions)
    scene = LesionScene(name=name, kinematics=kinematics, regime=regime, Lp_tissue=base.Lp[0], lesions=lesions,
                        Y=base.Y, gamma=base.gamma, lam=base.lam, mu=base.mu, t_end=base.t_end)
    return scene, scales


LesionScene._none = _NO_FORCING
