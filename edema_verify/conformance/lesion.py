"""The conformance checks on lesion-scene geometries (a backend whose ``serves`` holds triples
``(kinematics, regime, "axisymmetric")``), and the exact off-centre reference as the kit sees it.

The kit's named checks (:data:`~edema_verify.conformance.checks.CHECKS`) run the radial
version on a backend that serves radial scenes and the version here on one that serves
axisymmetric lesion scenes (both, and both must pass, for a backend that serves both). A
check that has no axisymmetric version raises NotApplicable with the reason; nothing is
passed silently. What each check does for an axisymmetric backend:

===========================  ===================================================================
``rejects_bad_input``        the radial check's bad calls on an off-centre scene, and points
                             outside the ball / with ρ < 0 / NaN refused by ``fields``
``honours_serves``           every (kinematics, regime, geometry) of radial, axisymmetric
                             and 3-D scenes: served ones solved, the others Unsupported
``exact_small_strain``       off-centre scenes at ``--tol``: every reported quantity (the
                             fields over the backend's probe points and fixed points across the
                             lesion, the periphery maxima, the outflow) within its own estimate
                             (+ the reference's certified error + 1e-10) of :class:`ExactLesion`
``manufactured_convergence`` observed L² orders of p and u at fixed resolution, over the
                             backend's nested levels, against the manufactured (ρ, z) cases
                             (``manufactured/axisym.py``) and the exact off-centre reference
``properties``               p ≤ Ȳ and p ≥ 0 (within the error indicator of two nested levels), global
                             balance (the capillary inflow by an independent quadrature of the
                             backend's p against its outflow), mirror symmetry about z = 0 at d = 0,
                             Lp̄ = 0 gives p = u = 0, Γ̄ = 1e8 gives the Γ̄ = ∞ (p = 0 on r = 1) answer
``agrees_with_spectral``     d = 0 on five rays: every radial quantity, the periphery maxima and
                             the outflow within the estimate of the radial spectral answer; the
                             non-radial displacement u_θ within the estimate of u
``dynamic_*``                not applicable (no dynamic lesion scenes in ``serves``)
``stiff_sweep``              not applicable (the stiff/extreme grid is radial)
===========================  ===================================================================

**The reference's certified error.** :class:`~edema_verify.exact_offcentre.ExactOffCentre`
certifies (by its coefficient tail) max|δp| ≤ e_p S_p, max|δu| ≤ e_u S_u, max|δ∇p| ≤ e_∇p S_∇p
and max‖δ∇u‖_F ≤ e_∇u S_∇u over the ball (``error_estimate``, ``scales``), each e at least
:data:`ROUNDING_FLOOR` (the tail does not see rounding). Every reported
quantity is a fixed function of those, so :func:`reference_bars` bounds it: f, u along e_r by
δu; strains and stretches (and the principal stretch) by δ∇u; J by √3 δ∇u; a compressive stress
by δp + (√3|λ̄| + 2μ̄) δ∇u; the outflow (a mean of −∂p/∂r) by δ∇p; a periphery maximum by its
field's bar (the maximiser is found by dense sampling then a pattern search to 1e-9 in position,
:meth:`ExactLesion.periphery`; at a smooth maximum the value is then exact to rounding).
"""
from __future__ import annotations

import functools
import math

import numpy as np

from ..errors import ConvergenceError, Unsupported, ValidationError

__all__ = ["geometries", "ExactLesion", "exact_lesion", "reference_bars", "off_centre", "CHECKS_BY_GEOMETRY",
           "meridian_l2", "LESION_FIELDS", "MAXIMA"]

#: the fields of a lesion answer the kit compares (INTERFACE's radial names along e_r, e_θ, and the principal ones)
LESION_FIELDS = ("p", "f", "u", "u_theta", "J", "strain_r", "strain_t", "stretch_r", "stretch_t",
                 "compressive_stress_r", "compressive_stress_t", "principal_stretch", "principal_compressive_stress")
#: periphery maximum -> its field (the radial four first; the principal two when the backend reports them)
MAXIMA = {"max_compressive_stress_r": "compressive_stress_r", "max_compressive_stress_t": "compressive_stress_t",
          "max_stretch_r": "stretch_r", "max_stretch_t": "stretch_t",
          "max_compressive_stress": "principal_compressive_stress", "max_stretch": "principal_stretch"}
RADIAL_MAXIMA = tuple(list(MAXIMA)[:4])
#: the least relative error bar of the exact reference: the tail estimate does not cover rounding, and
#: the measured interface/boundary residuals of the series are 1e-14 – 1e-13 of the field scales
#: (exact_offcentre.py); e.g. p on r = 1 at Γ̄ = ∞ is 1.5e-15 where the tail alone certifies 2e-16
ROUNDING_FLOOR = 1e-13
#: the ``--tol`` of the lesion checks, quick and full (exact_small_strain runs every full one). Quick is
#: loose on purpose: what is graded is that every estimate holds against the truth, at whatever level
#: the backend stops (axisym P2 stops at n = 4, level 1-2; P1 at level 3, in 1-2 s)
QUICK_TOL = 5e-2
FULL_TOLS = (1e-2, 3e-3)


def _tols(quick):
    return (QUICK_TOL,) if quick else FULL_TOLS


def _fail(msg):
    from .checks import CheckFailed
    raise CheckFailed(" ".join(str(msg).split())[:300])


def _na(msg):
    from .checks import NotApplicable
    raise NotApplicable(msg)


def geometries(be) -> set:
    """The geometries a backend's ``serves`` names ("radial" for the pairs)."""
    from ..backends.base import served
    return {g for _, _, g in served(be.serves)}


def _serves(be, kin, regime="steady", geometry="axisymmetric") -> bool:
    from ..backends.base import served
    return (kin, regime, geometry) in served(be.serves)


def _need(be, *kins, regime="steady"):
    if not any(_serves(be, k, regime) for k in kins):
        _na(f"serves no {regime} {' or '.join(k + '-strain' for k in kins)} axisymmetric scene")


def off_centre(kinematics="small", a=0.25, d=0.35, L1=10.0, L2=0.1, gamma=1.0, **kw):
    """An off-centre lesion scene (radius a at (0, 0, d); Lp̄ L1 inside, L2 outside)."""
    from ..lesions import LesionScene
    return LesionScene.off_centre(a=a, d=d, Lp_lesion=L1, Lp_tissue=L2, kinematics=kinematics, gamma=gamma, **kw)


def _adaptive(be):
    return bool(getattr(be, "adaptive", False))


def _solve_tol(be, sc, tol):
    try:
        return be.solve(sc, tol=tol)
    except ConvergenceError as exc:
        _fail(f"{_label(sc)}: tol {tol:g} failed: {exc}")


def _solve_fixed(be, sc, n=None, level=0):
    """A fixed-resolution answer (an adaptive backend: at tol 1e-3)."""
    if _adaptive(be):
        return be.solve(sc, tol=1e-3)
    return be.solve(sc, n=be.default_n if n is None else n, level=level)


def _label(sc) -> str:
    L = sc.lesions[0] if sc.lesions else None
    g = "∞" if math.isinf(sc.gamma) else f"{sc.gamma:g}"
    where = f"a = {L.radius:g}, d = {L.centre[2]:g}, Lp̄ {L.Lp:g}/{sc.Lp_tissue:g}" if L is not None else "no lesion"
    return f"{sc.kinematics} {where}, Γ̄ = {g}"


def _cart(rho, z):
    rho, z = np.asarray(rho, float).ravel(), np.asarray(z, float).ravel()
    return np.stack([rho, 0.0 * rho, z], -1)


def fixed_points(sc) -> np.ndarray:
    """Cartesian (φ = 0) points every comparison includes: the z axis, the equator, and rings just
    inside, on and just outside the lesion surface."""
    L = sc.lesions[0]
    a, d = L.radius, L.centre[2]
    t = np.linspace(0.0, math.pi, 13)
    pts = [_cart(0 * np.linspace(-1, 1, 41), np.linspace(-1, 1, 41)), _cart(np.linspace(0, 1, 21), 0 * np.arange(21))]
    for s in (0.98, 1.0, 1.02):
        r = s * a
        pts.append(_cart(r * np.sin(t), d + r * np.cos(t)))
    X = np.vstack(pts)
    return X[np.linalg.norm(X, axis=1) <= 1.0]


def comparison_points(sol, sc) -> np.ndarray:
    """The backend's own probe (``sol.probe_points()``, e.g. every node and interior points per
    element) plus :func:`fixed_points`; without a probe, a dense fixed meridian sample."""
    own = getattr(sol, "probe_points", None)
    X = np.asarray(own(), dtype=float) if callable(own) else _dense_sample()
    return np.vstack([X, fixed_points(sc)])


@functools.lru_cache(maxsize=1)
def _dense_sample():
    r, t = np.meshgrid(np.linspace(0, 1, 101), np.linspace(0, math.pi, 101))
    return _cart((r * np.sin(t)).ravel(), (r * np.cos(t)).ravel())


# ---- the exact reference as the kit uses it ------------------------------------------------------
def reference_bars(ex, lam, mu) -> dict:
    """Absolute error bars of every reported quantity from ExactOffCentre's certified tail
    (module docstring)."""
    e, S = ex.error_estimate, ex.scales
    floor = ROUNDING_FLOOR
    dp, du = max(e["p"], floor) * S["p"], max(e["u"], floor) * S["u"]
    dgp, dgu = max(e["grad_p"], floor) * S["grad_p"], max(e["grad_u"], floor) * S["grad_u"]
    stress = dp + (math.sqrt(3.0) * abs(lam) + 2.0 * mu) * dgu
    bars = {"p": dp, "f": du, "u": du, "u_theta": du, "u_rho": du, "u_z": du, "J": math.sqrt(3.0) * dgu,
            "strain_r": dgu, "strain_t": dgu, "stretch_r": dgu, "stretch_t": dgu, "principal_stretch": dgu,
            "compressive_stress_r": stress, "compressive_stress_t": stress, "principal_compressive_stress": stress,
            "outflow": dgp}
    for k, fld in MAXIMA.items():
        bars[k] = bars[fld]
    return bars


class ExactLesion:
    """ExactOffCentre of a small-strain, unforced, one-lesion axisymmetric scene, with the kit's
    reported quantities: :meth:`fields` (:mod:`edema_verify.physics3d` names and u_ρ, u_z) at
    Cartesian points, :meth:`periphery` (maxima over the healthy tissue, with their points),
    :meth:`outflow` and :attr:`bars` (:func:`reference_bars`)."""

    def __init__(self, scene, tol=1e-12):
        from ..exact_offcentre import ExactOffCentre
        if scene.kinematics != "small":
            raise ValidationError("the exact off-centre reference is small strain only; a finite-strain lesion "
                                  "scene has no reference to grade against")
        if getattr(scene, "geometry", "radial") != "axisymmetric":
            raise ValidationError(f"the exact off-centre reference needs one lesion on the z axis (geometry "
                                  f"'axisymmetric'), got geometry {getattr(scene, 'geometry', 'radial')!r}")
        if scene.regime != "steady":
            raise ValidationError("the exact off-centre reference is steady only")
        self.scene = scene
        self.ex = ExactOffCentre.from_scene(scene, tol=tol)
        self.bars = reference_bars(self.ex, scene.lam, scene.mu)
        self._per = None
        #: per periphery maximum, the pattern search's remaining error: its gain over the last 3 rounds
        #: (the spacing falls ×3 per round, so a smooth maximum's gain falls ×9) + rounding
        self.search_error = {}

    def fields(self, X) -> dict:
        from .. import physics3d
        X = np.asarray(X, dtype=float)
        e = self.ex.eval_cartesian(X)
        F = physics3d.derived(X, e["u"], e["grad_u"], e["p"], self.scene.lam, self.scene.mu, "small")
        rho = np.hypot(X[:, 0], X[:, 1])
        safe = np.where(rho > 0, rho, 1.0)
        c, s = np.where(rho > 0, X[:, 0] / safe, 1.0), np.where(rho > 0, X[:, 1] / safe, 0.0)
        F["u_rho"] = c * e["u"][:, 0] + s * e["u"][:, 1]
        F["u_z"] = e["u"][:, 2]
        return F

    def fields_rz(self, rho, z) -> dict:
        return self.fields(_cart(rho, z))

    def outflow(self) -> float:
        return float(self.ex.outflow())

    def periphery(self) -> dict:
        """{maximum: value} over the tissue (outside the lesion): dense samples of the interior and of
        both circles, polished by a shrinking pattern search (:meth:`_periphery`)."""
        if self._per is None:
            self._per = self._periphery()
        return dict(self._per[0])

    def periphery_locations(self) -> dict:
        self.periphery()
        return {k: v.copy() for k, v in self._per[1].items()}

    def _periphery(self, rounds=16):
        """Sample the tissue (a polar grid about the origin, outside the lesion) and both circles densely,
        then zoom in on the best samples of each maximum: patterns of 5 × 5 points (1-D: 9 along a circle)
        about the incumbent, the spacing divided by 3 per round, only feasible points (in the ball,
        outside the lesion). 16 rounds take the spacing below 1e-9."""
        L = self.scene.lesions[0]
        a, d = L.radius, L.centre[2]
        th = np.linspace(0.0, math.pi, 1201)
        r, t = np.meshgrid(np.linspace(0, 1, 161), np.linspace(0, math.pi, 161))
        rho, z = (r * np.sin(t)).ravel(), (r * np.cos(t)).ravel()
        keep = rho ** 2 + (z - d) ** 2 >= a * a
        rho, z = rho[keep], z[keep]
        circles = [(1.0, 0.0), (a, d)]
        Fc = [self.fields_rz(R0 * np.sin(th), zc + R0 * np.cos(th)) for R0, zc in circles]
        Fi = self.fields_rz(rho, z)
        off1 = np.linspace(-1.0, 1.0, 9)
        g = np.linspace(-1.0, 1.0, 5)
        off2 = np.array([(x, y) for x in g for y in g]).T
        vals, locs = {}, {}
        for k, fld in MAXIMA.items():
            cands = []
            for (R0, zc), F in zip(circles, Fc):                 # along a circle: its polar angle s
                j = int(np.argmax(F[fld]))
                s_, best, step = th[j], float(F[fld][j]), th[1] - th[0]
                gains = []
                for _ in range(rounds):
                    S = np.clip(s_ + step * off1, 0.0, math.pi)
                    v = self.fields_rz(R0 * np.sin(S), zc + R0 * np.cos(S))[fld]
                    m = int(np.argmax(v))
                    gains.append(max(float(v[m]) - best, 0.0))
                    if v[m] >= best:
                        s_, best = float(S[m]), float(v[m])
                    step /= 3.0
                cands.append((best, (R0 * math.sin(s_), zc + R0 * math.cos(s_)), sum(gains[-3:])))
            j = int(np.argmax(Fi[fld]))
            x, best, step = np.array([rho[j], z[j]]), float(Fi[fld][j]), 1.0 / 160
            gains = []
            for _ in range(rounds):
                P = x[:, None] + step * off2
                P[0] = np.maximum(P[0], 0.0)
                ok = (P[0] ** 2 + P[1] ** 2 <= 1.0) & (P[0] ** 2 + (P[1] - d) ** 2 >= a * a)
                gains.append(0.0)
                if np.any(ok):
                    P = P[:, ok]
                    v = self.fields_rz(P[0], P[1])[fld]
                    m = int(np.argmax(v))
                    gains[-1] = max(float(v[m]) - best, 0.0)
                    if v[m] >= best:
                        x, best = P[:, m].copy(), float(v[m])
                step /= 3.0
            cands.append((best, (float(x[0]), float(x[1])), sum(gains[-3:])))
            best, where, gain = max(cands, key=lambda c: c[0])
            vals[k] = float(best)
            locs[k] = np.array([where[0], 0.0, where[1]])
            self.search_error[k] = float(gain) + 4 * np.finfo(float).eps * abs(best)
        return vals, locs

    def quantities(self, X, keys=None):
        """:class:`~edema_verify.quantities.Quantities` at X (fields :data:`LESION_FIELDS`, the maxima
        ``keys`` and the outflow), scales as for every answer."""
        from ..quantities import Quantities
        F = self.fields(X)
        fields = {k: np.asarray(F[k]) for k in LESION_FIELDS}
        per = self.periphery()
        scalars = {k: per[k] for k in (keys if keys is not None else MAXIMA)}
        scalars["outflow"] = self.outflow()
        return Quantities(fields, scalars, _lesion_scales(fields, scalars))


@functools.lru_cache(maxsize=16)
def _exact_cached(key, tol):
    return ExactLesion(key, tol)


def exact_lesion(scene, tol=1e-12) -> ExactLesion:
    """:class:`ExactLesion`, cached per (scene, tol) (scenes without forcing are hashable)."""
    try:
        return _exact_cached(scene, tol)
    except TypeError:                       # unhashable: no cache
        return ExactLesion(scene, tol)


def _lesion_scales(fields, scalars):
    """Scales as in :mod:`edema_verify.quantities` (fields: max|field| floored at 1e-4 max|p|; a maximum:
    its field's; the outflow: |outflow| with the same floor), for every lesion field."""
    from ..norms import field_scale, scalar_scale
    p = fields["p"]
    sc = {k: field_scale(v, p) for k, v in fields.items()}
    for k, v in scalars.items():
        sc[k] = sc[MAXIMA[k]] if k in MAXIMA and MAXIMA[k] in sc else scalar_scale(v, p)
    return sc


def lesion_quantities(sol, X):
    """The answer's reported quantities at X: :data:`LESION_FIELDS` it has, its periphery maxima
    and outflow (missing radial maxima or outflow: a failure)."""
    from ..quantities import Quantities
    F = sol.fields(X)
    fields = {k: np.asarray(F[k]) for k in LESION_FIELDS if k in F}
    missing = [k for k in ("p", "u", "J", "strain_r", "strain_t", "compressive_stress_r", "compressive_stress_t")
               if k not in fields]
    if missing:
        _fail(f"fields(X) lacks {', '.join(missing)}")
    per = dict(sol.periphery())
    lack = [k for k in RADIAL_MAXIMA if k not in per]
    if lack:
        _fail(f"periphery() lacks {', '.join(lack)}")
    scalars = {k: float(v) for k, v in per.items() if k in MAXIMA}
    scalars["outflow"] = float(sol.outflow())
    return Quantities(fields, scalars, _lesion_scales(fields, scalars))


def true_errors(sol, ref: ExactLesion, sc):
    """(relative error per reported quantity, the reference's own relative error per quantity) of
    an answer against the exact reference, over :func:`comparison_points`."""
    X = comparison_points(sol, sc)
    q = lesion_quantities(sol, X)
    r = ref.quantities(X, keys=[k for k in q.scalars if k != "outflow"])
    out, unc = {}, {}
    for k in q.fields:
        s = r.scales["u"] if k == "u_theta" else r.scales[k]        # u_θ (≈ 0 near the axis): u's scale
        out[k] = float(np.max(np.abs(q.fields[k] - r.fields[k]))) / s
        unc[k] = ref.bars[k] / s
    for k, v in q.scalars.items():
        out[k] = abs(v - r.scalars[k]) / r.scales[k]
        unc[k] = ref.bars[k] / r.scales[k]
    return out, unc


# ---- L² errors by a fixed quadrature (the public contract: sol.eval(X)) ----------------------------
@functools.lru_cache(maxsize=1)
def _quadrature(panels_r=48, panels_t=96, k=3):
    """Composite Gauss–Legendre in (r, θ) over the meridian half-disc, weights of ρ dρ dz = r² sinθ dr dθ
    (the constant 2π dropped); Cartesian points at φ = 0."""
    g, w = np.polynomial.legendre.leggauss(k)
    er = np.linspace(0.0, 1.0, panels_r + 1)
    et = np.linspace(0.0, math.pi, panels_t + 1)
    r = (0.5 * (er[:-1, None] + er[1:, None]) + 0.5 * np.diff(er)[:, None] * g).ravel()
    wr = (0.5 * np.diff(er)[:, None] * w).ravel()
    t = (0.5 * (et[:-1, None] + et[1:, None]) + 0.5 * np.diff(et)[:, None] * g).ravel()
    wt = (0.5 * np.diff(et)[:, None] * w).ravel()
    R, T = np.meshgrid(r, t, indexing="ij")
    W = np.outer(wr, wt) * R ** 2 * np.sin(T)
    return _cart(R * np.sin(T), R * np.cos(T)), W.ravel()


def meridian_l2(sol, exact_rz) -> dict:
    """L² norms (over the ball, by :func:`_quadrature`) of the errors of p and u = (u_ρ, u_z) of an
    answer against ``exact_rz(ρ, z)`` -> {"p", "u_rho", "u_z", ...}."""
    X, W = _quadrature()
    e = sol.eval(X)
    ex = exact_rz(X[:, 0], X[:, 2])
    u = np.asarray(e["u"])
    return {"p": float(np.sqrt(np.sum(W * (np.asarray(e["p"]) - ex["p"]) ** 2))),
            "u": float(np.sqrt(np.sum(W * ((u[:, 0] - ex["u_rho"]) ** 2 + (u[:, 2] - ex["u_z"]) ** 2))))}


def _exact_scale(exact_rz):
    X, W = _quadrature()
    ex = exact_rz(X[:, 0], X[:, 2])
    return {"p": float(np.sqrt(np.sum(W * ex["p"] ** 2))),
            "u": float(np.sqrt(np.sum(W * (ex["u_rho"] ** 2 + ex["u_z"] ** 2))))}


# ---- the checks ------------------------------------------------------------------------------------
_BAD = [dict(n=0), dict(n=-3), dict(n=2.5), dict(tol=0.0), dict(tol=-1e-6), dict(tol=float("nan")),
        dict(tol=float("inf")), dict(n=10, tol=1e-6), dict(n=10, not_an_option=1), dict(tol=1e-6, not_an_option=1)]


def rejects_bad_input(be, quick=True):
    """The radial check's bad resolutions, tolerances and options on an off-centre scene (ValidationError),
    and, on an answer, points outside the ball or NaN refused by ``fields`` (a ValueError, of which
    ValidationError is one: never an answer)."""
    kin = next(k for k in ("small", "finite") if _serves(be, k))
    sc = off_centre(kin)
    bad = list(_BAD) + ([dict(n=10)] if _adaptive(be) else [])
    for kw in bad:
        try:
            be.solve(sc, **kw)
        except ValidationError:
            continue
        except Exception as exc:
            _fail(f"solve(**{kw}) of an axisymmetric scene raised {type(exc).__name__} instead of ValidationError: {exc}")
        _fail(f"solve(**{kw}) of an axisymmetric scene was accepted")
    sol = _solve_fixed(be, sc, n=getattr(be, "tol_n", None))
    pts = {"outside the ball (|X| = 1.5)": [[0.0, 0.0, 1.5]], "outside the ball (x = 1.2)": [[1.2, 0.0, 0.0]],
           "NaN": [[float("nan"), 0.0, 0.2]]}
    for what, X in pts.items():
        try:
            sol.fields(np.array(X))
        except ValueError:                  # ValidationError is one; a refusal, not an answer
            continue
        except Exception as exc:
            _fail(f"fields at a point {what} raised {type(exc).__name__} instead of ValidationError: {exc}")
        _fail(f"fields at a point {what} was accepted")
    return f"{len(bad)} bad calls refused with ValidationError, {len(pts)} bad points refused"


def _scene_for(kin, regime, geometry):
    from ..lesions import Lesion, LesionScene
    from ..scene import named_scene
    if geometry == "radial":
        return named_scene("fig3" if regime == "steady" else "fig5", kinematics=kin).replace(regime=regime,
                                                                                            t_end=1.0)
    t_end = 1.0 if regime == "dynamic" else None
    if geometry == "axisymmetric":
        return off_centre(kin, regime=regime, t_end=t_end)
    return LesionScene(kinematics=kin, regime=regime, t_end=t_end, Lp_tissue=0.1,
                       lesions=(Lesion(centre=(0.3, 0.0, 0.0), radius=0.2, Lp=5.0),))


def honours_serves(be, quick=True):
    """Every (kinematics, regime, geometry) of radial, axisymmetric and 3-D scenes: one outside
    ``serves`` is refused with Unsupported, never mis-solved; one inside is solved, and the answer
    gives finite fields at a point, its periphery maxima and its outflow."""
    from ..backends.base import served
    entries = served(be.serves)
    refused = solved = 0
    for geo in ("radial", "axisymmetric", "3d"):
        for kin in ("finite", "small"):
            for regime in ("steady", "dynamic"):
                sc = _scene_for(kin, regime, geo)
                ok = (kin, regime, geo) in entries
                what = f"{regime} {kin}-strain {geo}"
                try:
                    if _adaptive(be):
                        sol = be.solve(sc, tol=1e-2 if geo != "radial" else 1e-4)
                    else:
                        sol = be.solve(sc, n=be.dynamic_n if regime == "dynamic" else be.default_n)
                except Unsupported:
                    if ok:
                        _fail(f"refused {what} scenes, which it declares in serves")
                    refused += 1
                    continue
                except ConvergenceError as exc:
                    if not ok:
                        _fail(f"tried {what} scenes, which it does not serve (ConvergenceError: {exc})")
                    continue
                if not ok:
                    _fail(f"returned an answer for {what} scenes, which it does not declare in serves")
                if geo != "radial" and regime == "steady":
                    F = sol.fields(np.array([[0.1, 0.0, 0.2], [0.0, 0.0, -0.5]]))
                    vals = [np.asarray(F["p"]), np.asarray(F["u"]), np.array(list(sol.periphery().values())),
                            np.array([sol.outflow()])]
                    if not all(np.all(np.isfinite(v)) for v in vals):
                        _fail(f"{what}: the answer has non-finite fields, maxima or outflow")
                solved += 1
    return f"serves {len(entries)} triple(s): solved {solved}, refused the other {refused} of 12"


def _exact_scenes(quick):
    s = [off_centre("small", a=0.25, d=0.35, gamma=1.0),
         off_centre("small", a=0.2, d=0.6, gamma=math.inf, L1=30.0, L2=1.0),
         off_centre("small", a=0.3, d=0.2, gamma=0.05, L1=100.0, L2=0.5, Y=2.0, lam=1.0, mu=0.3)]
    return s[:1] if quick else s


def exact_small_strain(be, quick=True):
    """Off-centre small-strain scenes (quick: a = 0.25, d = 0.35, Γ̄ = 1 at tol 5e-2; full: three scenes
    at tol 1e-2 and 3e-3) against the exact reference: the estimate ≤ tol, and every reported
    quantity within its estimate + the reference's certified error + 1e-10."""
    _need(be, "small")
    worst_eff, n = math.inf, 0
    for sc in _exact_scenes(quick):
        ref = exact_lesion(sc)
        for tol in _tols(quick):
            sol = _solve_tol(be, sc, tol)
            est = sol.error_estimate or {}
            rel = est.get("relative")
            if rel is None or not rel <= tol:
                _fail(f"{_label(sc)}: error_estimate relative = {rel} > tol {tol:g} (a --tol answer must meet its tol)")
            true, unc = true_errors(sol, ref, sc)
            for k, v in true.items():
                e = est.get(k, est["relative"]) if k != "u_theta" else est.get("u", est["relative"])
                if v > e + unc[k] + 1e-10:
                    _fail(f"{_label(sc)}, tol {tol:g}: {k} off the exact off-centre solution by {v:.2e} > its "
                          f"estimate {e:.2e} + the reference's {unc[k]:.0e} + 1e-10")
                if v > 1e-11 and e > 0:
                    worst_eff = min(worst_eff, e / v)
            n += 1
    return f"{n} off-centre answer(s): every quantity within its estimate of the exact solution (least " \
           f"effectivity {worst_eff:.2g})"


class _Truth:
    def __init__(self, name, scene, exact_rz, uncertainty=0.0):
        self.name, self.scene, self.exact_rz, self.uncertainty = name, scene, exact_rz, uncertainty


def _truths(be, quick):
    out = []
    forced = bool(getattr(be, "forcing", True))
    if forced:
        from ..manufactured import axisym as mx
        names = [n for n in mx.names() if _serves(be, mx.case(n).scene.kinematics)]
        for name in (names[:1] if quick else names):
            c = mx.case(name)
            out.append(_Truth(f"manufactured {name}", c.scene, c.exact_rz))
    if _serves(be, "small"):
        sc = off_centre("small", a=0.25, d=0.35, gamma=1.0)
        ex = exact_lesion(sc)
        out.append(_Truth("exact off-centre (a = 0.25, d = 0.35, Γ̄ = 1)", sc, ex.ex.eval,
                          uncertainty=ex.ex.error_estimate["relative"]))
    return out


def _ignores_forcing(be, truth, n, level):
    try:
        a = be.solve(truth.scene, n=n, level=level)
        import dataclasses
        b = be.solve(dataclasses.replace(truth.scene, forcing=None), n=n, level=level)
    except (ConvergenceError, Unsupported, ValidationError):
        return
    X = _dense_sample()
    ea, eb = a.eval(X), b.eval(X)
    scale = max(float(np.max(np.abs(ea["p"]))), float(np.max(np.abs(ea["u"]))), 1e-300)
    d = max(float(np.max(np.abs(np.asarray(ea[k]) - np.asarray(eb[k])))) for k in ("p", "u"))
    if d <= 1e-12 * scale:
        _fail(f"{truth.name}: the answer with the manufactured forcing equals the answer without it (max "
              f"difference {d:.1e} ≤ 1e-12 × {scale:.2g}): the backend ignores scene.forcing")


def _order_study(be, truth, quick):
    from ..norms import fit_order
    from ..studies import order_matches, order_text, resolutions, select_asymptotic
    res = resolutions(be)
    if quick and len(res) > 4:
        res = res[:-1]                     # quick: one level fewer (still ≥ 4 refinements)
    h, errs = [], {"p": [], "u": []}
    for n, lev in res:
        sol = be.solve(truth.scene, n=n, level=lev)
        e = meridian_l2(sol, truth.exact_rz)
        h.append(1.0 / (n * 2 ** lev))
        for k in errs:
            errs[k].append(e[k])
    scale = _exact_scale(truth.exact_rz)
    expected = be.orders.get("L2")
    if expected is None:
        _fail(f"{truth.name}: the backend declares no L2 order (orders = {be.orders})")
    got = []
    for k, err in errs.items():
        floor = 100 * truth.uncertainty * scale[k]
        use = [i for i in select_asymptotic(h, err, scale[k]) if err[i] > floor]
        shown = ['%.1e' % e for e in err]
        if len(use) < 4:
            _fail(f"{truth.name}: {k} L2: {len(use)} asymptotic refinements < 4 needed (errors {shown})")
        order = fit_order(np.asarray(h)[use], np.asarray(err)[use])
        if not order_matches(order, expected):
            hint = " — the error does not fall with refinement" if err[-1] > 0.25 * err[0] else ""
            _fail(f"{truth.name}: {k} L2 observed order {order:.2f}, declared {order_text(expected)} (allowed ±0.15; "
                  f"errors {shown}){hint}")
        got.append(f"{k} {order:.2f}")
    return f"{truth.name}: L2 orders {', '.join(got)}"


def manufactured_convergence(be, quick=True):
    """Observed L² orders of p and u over the backend's nested levels (``refinement``; quick: one
    level fewer) against the manufactured (ρ, z) cases (forced; quick: the first served) and the
    exact off-centre reference (small strain): within ±0.15 of the declared ``orders["L2"]`` over
    ≥ 4 asymptotic refinements. Gradients are not graded here: ``eval`` may return recovered
    gradients, which converge faster than the declared H1 order."""
    _need(be, "small", "finite")
    if _adaptive(be):
        _na("an adaptive-only lesion backend has no nested levels to study (not yet graded by tolerance sweep)")
    truths = _truths(be, quick)
    if not truths:
        _na("no axisymmetric manufactured case or exact reference of a kinematics it serves")
    notes = []
    for t in truths:
        if t.scene.forcing is not None:
            n, lev = __import__("edema_verify.studies", fromlist=["resolutions"]).resolutions(be)[0]
            _ignores_forcing(be, t, n, lev)
        notes.append(_order_study(be, t, quick))
    return "; ".join(notes)


def _property_scenes(be, quick):
    s = []
    if _serves(be, "small"):
        s += [off_centre("small", a=0.3, d=0.4, L1=30.0, L2=1.0, gamma=0.01),
              off_centre("small", a=0.2, d=0.0, L1=30.0, L2=0.5, gamma=0.5)]
    if _serves(be, "finite"):
        s += [off_centre("finite", a=0.25, d=0.0, L1=10.0, L2=0.1, gamma=1.0, Y=0.5),
              off_centre("finite", a=0.25, d=0.35, L1=10.0, L2=0.1, gamma=math.inf, Y=0.5)]
    if quick:                # quick: the small-strain pair, or (finite strain only) the first finite scene
        s = [x for x in s if x.kinematics == "small"] or s[:1]
    return s


def _nested(be, sc):
    """An answer with an error indicator per quantity: the finer of two nested fixed levels (``tol_n``,
    levels 1 and 2), with the relative change of p, u and the outflow between them as the indicator (an
    upper bound of the finer level's error while the error falls at least ×2 per level); an adaptive
    backend: its answer at tol 1e-3 and its own estimate."""
    if _adaptive(be):
        sol = _solve_tol(be, sc, 1e-3)
        return sol, dict(sol.error_estimate or {})
    n = getattr(be, "tol_n", None) or be.default_n
    try:
        a, b = be.solve(sc, n=n, level=1), be.solve(sc, n=n, level=2)
    except ConvergenceError as exc:
        _fail(f"{_label(sc)}: fixed resolution n = {n}, level 1 or 2 failed: {exc}")
    X = comparison_points(b, sc)
    ea, eb = a.eval(X), b.eval(X)
    rel = lambda x, y: float(np.max(np.abs(np.asarray(x) - np.asarray(y)))) / max(float(np.max(np.abs(y))), 1e-300)
    out = abs(float(a.outflow()) - float(b.outflow())) / max(abs(float(b.outflow())), 1e-300)
    return b, {"p": rel(ea["p"], eb["p"]), "u": rel(ea["u"], eb["u"]), "outflow": out}


def _inflow(sol, sc):
    """(1/4π)∫ J Lp (Y − p) dV of the answer's own fields, by quadrature: the ball (about the origin)
    with the tissue's Lp̄, plus the lesion (about its centre) with the Lp̄ difference; and its scale
    (1/4π)∫ |J Lp Y| dV."""
    L = sc.lesions[0]
    Xb, Wb = _quadrature()
    Xl, Wl = _quadrature(24, 48, 3)
    Xl = L.centre + L.radius * Xl
    Wl = Wl * L.radius ** 3
    tot, scale = 0.0, 0.0
    for X, W, lp in ((Xb, Wb, sc.Lp_tissue), (Xl, Wl, L.Lp - sc.Lp_tissue)):
        F = sol.fields(X)
        J = np.asarray(F["J"]) if sc.kinematics == "finite" else 1.0
        tot += 0.5 * float(np.sum(W * J * lp * (sc.Y - np.asarray(F["p"]))))
        scale += 0.5 * float(np.sum(W * J * abs(lp * sc.Y)))
    return tot, max(scale, 1e-300)


def properties(be, quick=True):
    """Physical properties on a fixed sample of lesion scenes (quick: two small-strain, or one finite-strain
    scene for a finite-only backend; full: two of each served kinematics), each solved at two nested
    fixed levels (:func:`_nested`; their difference is the error indicator): p ≤ Ȳ and p ≥ 0 within
    the indicator of p, the global balance (capillary inflow by quadrature of the backend's own p
    against its outflow, within 1e-4 + the indicators of p and the outflow, relative to ∫|J Lp̄ Ȳ|),
    mirror symmetry about z = 0 at d = 0 (within twice the indicators + 1e-10); and Lp̄ = 0 gives
    p = u = 0 (1e-12), Γ̄ = 1e8 gives the Γ̄ = ∞ answer (p = 0 on r = 1) at the same resolution (p to
    1e-6 max|p|, the outflow to 1e-5)."""
    _need(be, "small", "finite")
    ran = 0
    for sc in _property_scenes(be, quick):
        lab = _label(sc)
        sol, est = _nested(be, sc)
        X = comparison_points(sol, sc)
        p = np.asarray(sol.fields(X)["p"])
        slack = est.get("p", est.get("relative", 0.0)) * max(float(np.max(np.abs(p))), 1e-300) + 1e-9 * sc.Y
        if np.max(p) - sc.Y > slack:
            _fail(f"{lab}: max p − Ȳ = {np.max(p) - sc.Y:.2e} > its error indicator {slack:.1e} (at {X[np.argmax(p)]})")
        if -np.min(p) > slack:
            _fail(f"{lab}: min p = {np.min(p):.2e} < −(its error indicator) {-slack:.1e} (at {X[np.argmin(p)]})")
        inflow, scale = _inflow(sol, sc)
        out = float(sol.outflow())
        mismatch = abs(inflow - out) / scale
        limit = 1e-4 + est.get("p", 0.0) + est.get("outflow", 0.0) * abs(out) / scale
        if mismatch > limit:
            _fail(f"{lab}: balance: capillary inflow {inflow:.6e} (quadrature of its p) against its outflow "
                  f"{out:.6e}: mismatch {mismatch:.2e} > {limit:.1e} (relative to ∫|J Lp̄ Ȳ| = {scale:.3e})")
        ran += 2
        if sc.symmetric_in_z:
            rng = np.random.default_rng(1)
            r = np.sqrt(rng.uniform(0, 0.999, 300))
            t = rng.uniform(0, math.pi / 2, 300)
            up, down = _cart(r * np.sin(t), r * np.cos(t)), _cart(r * np.sin(t), -r * np.cos(t))
            a, b = sol.eval(up), sol.eval(down)
            ua, ub = np.asarray(a["u"]), np.asarray(b["u"])
            pa, pb = np.asarray(a["p"]), np.asarray(b["p"])
            for what, x, y, e in (("p", pa, pb, est.get("p", 0.0)), ("u_ρ", ua[:, 0], ub[:, 0], est.get("u", 0.0)),
                                  ("u_z", ua[:, 2], -ub[:, 2], est.get("u", 0.0))):
                sc_ = max(float(np.max(np.abs(x))), float(np.max(np.abs(ua))) if what != "p" else 0.0, 1e-300)
                d = float(np.max(np.abs(x - y)))
                lim = (2 * e + 1e-10) * sc_
                if d > lim:
                    _fail(f"{lab}: mirror symmetry about z = 0: {what}(ρ, z) {'+' if what == 'u_z' else '−'} "
                          f"{what}(ρ, −z) up to {d:.2e} > {lim:.1e} (twice its error indicator + 1e-10)")
            ran += 1
    import dataclasses
    base = _property_scenes(be, True)[0]
    zero = dataclasses.replace(base, Lp_tissue=0.0, gamma=1.0,
                               lesions=(dataclasses.replace(base.lesions[0], Lp=0.0),))
    sol = _solve_fixed(be, zero)
    E = sol.eval(_dense_sample())
    mp, mu_ = float(np.max(np.abs(E["p"]))), float(np.max(np.abs(E["u"])))
    if mp > 1e-12 or mu_ > 1e-12:
        _fail(f"Lp̄ = 0 everywhere: max |p| = {mp:.2e}, max |u| = {mu_:.2e} (limit 1e-12 each)")
    # Γ̄ → ∞ reduces the Robin condition to p = 0 on r = 1: at one resolution the Γ̄ = 1e8 answer is the
    # Γ̄ = ∞ one (compared, not p itself on r = 1: a straight-edged mesh does not reach the sphere)
    sol, ref = _solve_fixed(be, dataclasses.replace(base, gamma=1e8)), _solve_fixed(be, dataclasses.replace(
        base, gamma=math.inf))
    t = np.linspace(0, math.pi, 50)
    X = np.vstack([_dense_sample(), _cart(np.sin(t), np.cos(t))])
    a, b = np.asarray(sol.eval(X)["p"]), np.asarray(ref.eval(X)["p"])
    scale = max(float(np.max(np.abs(b))), 1e-300)
    d = float(np.max(np.abs(a - b)))
    if d > 1e-6 * scale:
        _fail(f"Γ̄ = 1e8 against Γ̄ = ∞ (p = 0 on r = 1) at one resolution: p differs by {d:.2e} > 1e-6 max|p| = "
              f"{1e-6 * scale:.1e}")
    do = abs(float(sol.outflow()) - float(ref.outflow())) / max(abs(float(ref.outflow())), 1e-300)
    if do > 1e-5:
        _fail(f"Γ̄ = 1e8 against Γ̄ = ∞: outflow differs by {do:.2e} (relative) > 1e-5")
    ran += 2
    return f"{ran} property checks held on lesion scenes"


_RAYS = (0.0, 0.7, math.pi / 2, 2.2, math.pi)


def agrees_with_spectral(be, quick=True):
    """d = 0 (a = 0.2, Lp̄ 10/0.1; quick: small strain Γ̄ = 1; full: finite and small, Γ̄ = 0.01, 1, ∞) at
    tol 5e-2 (full: 1e-2) on five rays θ = 0, 0.7, π/2, 2.2, π: every radial quantity, the periphery maxima and the
    outflow within the backend's estimate + spectral's (tol 1e-10) + 1e-10 of the radial spectral
    answer, and u_θ within the estimate of u."""
    _need(be, "small", "finite")
    from ..api import solve
    from ..quantities import AT_KEYS, estimated
    n = 0
    kins = [k for k in ("small", "finite") if _serves(be, k)]
    for kin in (kins[:1] if quick else kins):
        for g in ((1.0,) if quick else (0.01, 1.0, math.inf)):
            sc = off_centre(kin, a=0.2, d=0.0, gamma=g)
            ref = solve(sc.radial(), "spectral", tol=1e-10)
            ue = estimated(ref.error_estimate)
            sol = _solve_tol(be, sc, _tols(quick)[0])
            est = sol.error_estimate
            R = np.linspace(0.0, 1.0, 101)
            G = ref.fields(R)
            lab = _label(sc)
            for th in _RAYS:
                F = sol.fields(np.stack([R * math.sin(th), 0 * R, R * math.cos(th)], -1))
                for k in AT_KEYS:
                    scale = max(float(np.max(np.abs(G[k]))), 1e-4 * float(np.max(np.abs(G["p"]))), 1e-300)
                    d = float(np.max(np.abs(np.asarray(F[k]) - G[k]))) / scale
                    lim = est.get(k, est["relative"]) + ue.get(k, 0.0) + 1e-10
                    if d > lim:
                        _fail(f"{lab}, ray θ = {th:.3g}: {k} differs from spectral by {d:.2e} > {lim:.2e} (its "
                              f"estimate + spectral's + 1e-10)")
                ut = np.asarray(F.get("u_theta", 0.0 * R))
                su = max(float(np.max(np.abs(G["u"]))), 1e-4 * float(np.max(np.abs(G["p"]))), 1e-300)
                lim = est.get("u", est["relative"]) + 1e-10
                if float(np.max(np.abs(ut))) / su > lim:
                    _fail(f"{lab}, ray θ = {th:.3g}: u_θ up to {np.max(np.abs(ut)) / su:.2e} of max|u| > {lim:.2e} "
                          f"(it must vanish at d = 0)")
            per, rp = sol.periphery(), ref.periphery()
            for k in RADIAL_MAXIMA:
                fld = MAXIMA[k]
                scale = max(float(np.max(np.abs(G[fld]))), 1e-4)
                d = abs(per[k] - rp[k]) / scale
                lim = est.get(k, est["relative"]) + ue.get(k, 0.0) + 1e-10
                if d > lim:
                    _fail(f"{lab}: {k} differs from spectral by {d:.2e} > {lim:.2e}")
            d = abs(sol.outflow() - ref.outflow()) / max(abs(ref.outflow()), 1e-300)
            lim = est.get("outflow", est["relative"]) + ue.get("outflow", 0.0) + 1e-10
            if d > lim:
                _fail(f"{lab}: outflow differs from spectral by {d:.2e} > {lim:.2e}")
            n += 1
    return f"{n} d = 0 scene(s): every quantity on 5 rays within its estimate of spectral"


def _not_dynamic(be, quick=True):
    _na("no dynamic axisymmetric scene in serves (lesion scenes are steady)")


def _not_stiff(be, quick=True):
    _na("the stiff/extreme grid is radial; it has no lesion-scene cases yet")


#: geometry -> check name -> its version for that geometry (a name missing: not applicable)
CHECKS_BY_GEOMETRY = {"axisymmetric": {
    "rejects_bad_input": rejects_bad_input, "honours_serves": honours_serves,
    "exact_small_strain": exact_small_strain, "manufactured_convergence": manufactured_convergence,
    "dynamic_convergence": _not_dynamic, "dynamic_against_laplace": _not_dynamic, "properties": properties,
    "stiff_sweep": _not_stiff, "agrees_with_spectral": agrees_with_spectral}}
