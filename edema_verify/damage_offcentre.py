"""Where the damage sits when the lesion moves off centre (issue 23).

For one spherical lesion of radius a centred at (0, 0, d), :func:`offcentre_rows` solves each
scene (axisymmetric backend, ``--tol``) and reports, over the healthy tissue, the largest
compressive stress λ_max(pI − σ_e) and the largest stretch √λ_max(FᵀF) (the periphery maxima
``max_compressive_stress`` and ``max_stretch`` of :class:`~edema_verify.backends.axisym.AxisymSolution`),
each with its certified relative estimate, the meridian point (ρ, z) where it is reached and
the class of that point (:func:`classify`).

**Where** (:func:`classify`, from the point x = (ρ, z), the lesion centre c = (0, d), radius a):

* ``"outer boundary"`` when x is nearer the outer surface than the lesion surface
  (1 − |x| < |x − c| − a);
* otherwise the point is on or near the lesion, classed by the angle ψ between x − c and +z
  (+z points from the lesion centre to the nearest outer surface): ``"lesion, boundary side"``
  (ψ < 60°), ``"lesion, centre side"`` (ψ > 120°), ``"lesion, flank"`` in between. At d = 0 every
  point of the lesion surface is equivalent (spherical symmetry: the solver's maximiser is an
  arbitrary one of them), so those maxima are ``"lesion (symmetric)"``.

**Which damage dominates** (:func:`dominance`): the paper gives no damage thresholds, so each
maximum is measured against its own value in the centred lesion (same Γ̄, Lp̄): the compressive
stress by S(d)/S(0), the stretch by the strain ratio (T(d) − 1)/(T(0) − 1). Moving the lesion
"makes compression dominate" where the first ratio exceeds the second, and stretch where the
second does; the rows carry both numbers, whatever they say.
"""
from __future__ import annotations

import math
import time

import numpy as np

from .lesions import LesionScene

__all__ = ["classify", "offcentre_scene", "offcentre_rows", "dominance", "markdown_table", "DEFAULTS", "D_VALUES",
           "GAMMAS", "LP_LESIONS", "offcentre_row", "row_of"]

DEFAULTS = dict(a=0.2, Lp_tissue=0.1, lam=0.5, mu=0.25, Y=1.0)
D_VALUES = tuple(round(0.1 * i, 10) for i in range(8))          # 0, 0.1, ..., 0.7
GAMMAS = (0.01, 1.0, 100.0)
LP_LESIONS = (10.0, 1000.0)


def classify(x, a: float, d: float) -> str:
    """The class of a meridian point x = (ρ, z) (module docstring)."""
    rho, z = float(x[0]), float(x[1])
    to_lesion = math.hypot(rho, z - d) - a
    if 1.0 - math.hypot(rho, z) < to_lesion:
        return "outer boundary"
    if d == 0.0:
        return "lesion (symmetric)"
    psi = math.degrees(math.atan2(rho, z - d))
    if psi < 60.0:
        return "lesion, boundary side"
    if psi > 120.0:
        return "lesion, centre side"
    return "lesion, flank"


def offcentre_scene(d, gamma, Lp_lesion, kinematics="finite", **kw) -> LesionScene:
    """The scene of one row: :data:`DEFAULTS` unless overridden."""
    p = dict(DEFAULTS, **kw)
    return LesionScene.off_centre(a=p["a"], d=d, Lp_lesion=Lp_lesion, Lp_tissue=p["Lp_tissue"], lam=p["lam"],
                                  mu=p["mu"], Y=p["Y"], gamma=gamma, kinematics=kinematics,
                                  name=f"offcentre d={d:g} G={gamma:g} Lp={Lp_lesion:g}")


def _radial_row(scene, tol):
    """d = 0 from the radial twin (``spectral``): the principal maxima are the larger of the radial
    and circumferential ones (the spherical frame is principal); every point of the maximising
    sphere is equivalent, the pole (0, R) is reported."""
    from .api import solve
    sol = solve(scene.radial(), "spectral", tol=tol)
    per, est = sol.periphery(), sol.error_estimate
    F = sol.fields(np.asarray(sol.R, dtype=float))
    out, loc, e = {}, {}, {"relative": est["relative"]}
    for key, a, b, fa, fb in (("max_compressive_stress", "max_compressive_stress_r", "max_compressive_stress_t",
                               "compressive_stress_r", "compressive_stress_t"),
                              ("max_stretch", "max_stretch_r", "max_stretch_t", "stretch_r", "stretch_t")):
        k = a if per[a] >= per[b] else b
        out[key], e[key] = per[k], est[k]
        f = fa if k == a else fb
        tissue = np.asarray(sol.R) >= scene.lesions[0].radius
        R = float(np.asarray(sol.R)[tissue][np.argmax(np.asarray(F[f])[tissue])])
        loc[key] = np.array([0.0, 0.0, R])
    return out, loc, e, None, "spectral (radial twin)"


def offcentre_rows(d_values=D_VALUES, gammas=GAMMAS, Lp_lesions=LP_LESIONS, tol=1e-2, kinematics="finite",
                   backend=None, progress=None, radial_at_centre=True, **scene_kw) -> list:
    """One row per (Γ̄, Lp̄ inside, d): both maxima over the healthy tissue with their certified
    relative estimates, points (ρ, z) and classes, the solve's resolution and wall time; then
    the ratios of :func:`dominance`. ``backend`` defaults to AxisymBackend(2); d = 0 is solved by
    the radial twin (``spectral``) unless ``radial_at_centre`` is False (in the axisymmetric
    solve every point of the lesion sphere is a maximiser, and the certified maximum of a field
    constant on a sphere converged irregularly: 427 s at Γ̄ = 100, Lp̄ = 1000)."""
    if backend is None:
        from .backends.axisym import AxisymBackend
        backend = AxisymBackend(2)
    rows = []
    for G in gammas:
        for L in Lp_lesions:
            for d in d_values:
                rows.append(offcentre_row(d, G, L, tol, kinematics, backend, radial_at_centre, **scene_kw))
                if progress is not None:
                    progress(rows[-1])
    return dominance(rows)


def offcentre_row(d, gamma, Lp_lesion, tol=1e-2, kinematics="finite", backend=None, radial_at_centre=True,
                  n=None, **scene_kw) -> dict:
    """One row of :func:`offcentre_rows` (a verified solve, or the solver's error raised); with ``n``
    the backend's fixed-resolution answer at every d (estimates None: verified, not certified)."""
    if backend is None:
        from .backends.axisym import AxisymBackend
        backend = AxisymBackend(2)
    sc = offcentre_scene(d, gamma, Lp_lesion, kinematics, **scene_kw)
    t0 = time.perf_counter()
    if n is not None:
        return row_of(backend.solve(sc, n=n), d, gamma, Lp_lesion, tol)
    if d == 0.0 and radial_at_centre:
        per, loc, est, res, how = _radial_row(sc, tol)
        return _row(sc, d, gamma, Lp_lesion, tol, kinematics, per, loc, est, res, how, time.perf_counter() - t0)
    return row_of(backend.solve(sc, tol=tol), d, gamma, Lp_lesion, tol)


def row_of(sol, d, gamma, Lp_lesion, tol) -> dict:
    """The row of :func:`offcentre_row` from a certified answer ``sol`` (or a fixed-resolution one,
    ``error_estimate`` None: estimates None, the method naming its resolution)."""
    est, how = sol.error_estimate, sol.backend
    if est is None:
        est = {"relative": None, "max_compressive_stress": None, "max_stretch": None}
        how = f"{sol.backend} n={sol.resolution.get('n')} level {sol.resolution.get('level', 0)} (not certified)"
    return _row(sol.scene, d, gamma, Lp_lesion, tol, sol.scene.kinematics, sol.periphery(),
                sol.periphery_locations(), est, sol.resolution.get("elements"), how,
                sol.setup_time + sol.solve_time)


def _row(sc, d, gamma, Lp_lesion, tol, kinematics, per, loc, est, res, how, wall):
    a = sc.lesions[0].radius
    row = {"gamma": gamma, "Lp_lesion": Lp_lesion, "d": d, "kinematics": kinematics, "tol": tol, "method": how,
           "wall_time": wall, "elements": res, "estimate": est["relative"]}
    for key, tag in (("max_compressive_stress", "compression"), ("max_stretch", "stretch")):
        x = loc[key]
        row[tag] = per[key]
        row[tag + "_estimate"] = est[key]
        row[tag + "_rho"], row[tag + "_z"] = float(np.hypot(x[0], x[1])), float(x[2])
        row[tag + "_where"] = classify((row[tag + "_rho"], row[tag + "_z"]), a, d)
    return row


def dominance(rows) -> list:
    """Adds to each row S(d)/S(0) (``compression_vs_centred``), (T(d) − 1)/(T(0) − 1)
    (``stretch_vs_centred``) and ``dominant``: which of the two grew more relative to the centred
    lesion (module docstring); rows without a d = 0 twin get None."""
    ref = {(r["gamma"], r["Lp_lesion"], r["kinematics"]): r for r in rows if r["d"] == 0.0}
    for r in rows:
        c = ref.get((r["gamma"], r["Lp_lesion"], r["kinematics"]))
        if c is None:
            r["compression_vs_centred"] = r["stretch_vs_centred"] = r["dominant"] = None
            continue
        r["compression_vs_centred"] = r["compression"] / c["compression"]
        r["stretch_vs_centred"] = (r["stretch"] - 1.0) / (c["stretch"] - 1.0)
        if r["d"] == 0.0:
            r["dominant"] = "reference"
        else:
            r["dominant"] = "compression" if r["compression_vs_centred"] > r["stretch_vs_centred"] else "stretch"
    return rows


def markdown_table(rows) -> str:
    """The rows as a markdown table (values with their relative estimates)."""
    head = ("| Γ̄ | Lp̄ lesion | d | max compressive stress (rel. est.) | at (ρ, z) | where | max stretch (rel. est.) "
            "| at (ρ, z) | where | S/S(0) | (T−1)/(T(0)−1) | grows more |")
    out = [head, "|" + "---|" * 12]
    for r in rows:
        f = lambda x: "—" if x is None else f"{x:.3f}"
        out.append(f"| {r['gamma']:g} | {r['Lp_lesion']:g} | {r['d']:g} | {r['compression']:.5f} ({r['compression_estimate']:.0e}) "
                   f"| ({r['compression_rho']:.3f}, {r['compression_z']:.3f}) | {r['compression_where']} "
                   f"| {r['stretch']:.5f} ({r['stretch_estimate']:.0e}) | ({r['stretch_rho']:.3f}, {r['stretch_z']:.3f}) "
                   f"| {r['stretch_where']} | {f(r['compression_vs_centred'])} | {f(r['stretch_vs_centred'])} "
                   f"| {r['dominant'] or '—'} |")
    return "\n".join(out)
