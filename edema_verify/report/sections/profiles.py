"""Profiles in the Fig 3 layout (J, strains, p, compressive stresses), and Fig 7 (finite against small strain)."""
from __future__ import annotations

from ..core import Part, Section
from ..figures import R_PLOT, fig3, fig7
from ..tasks import profile_task

GAMMAS = [0.01, 0.1, 1.0, 10.0, 100.0]


def _damage(scene):
    return scene.edges[0] if scene.edges else 0.0


class Profiles(Section):
    name = "profiles"
    title = "Profiles (Fig 3 layout)"
    needs = "a steady scene (the paper report: fig3 over Γ̄ = 0.01 … 100)"
    cost = (2.0, 2.5)

    regime, regime_note = "steady", "its profiles over time are in Dynamics"

    def build(self, ctx):
        from ...scene import named_scene
        if ctx.paper:
            fin = ctx.map(profile_task, [named_scene("fig3", gamma=g) for g in GAMMAS])
            small = ctx.map(profile_task, [named_scene("fig3", gamma=g, kinematics="small") for g in GAMMAS])
            fig3(fin, ctx.path("fig3.png"), "Fig 3: finite strain, $\\bar L_p$ = 10 (R < 0.2), 0.1 (R > 0.2)")
            ctx.data["fig3"] = {"finite": fin, "small": small}
            md = ("Collocation at tol 1e-9 (every plotted quantity certified), one curve per Γ̄; grey: the damaged "
                  "core; blue/brown: compressive/tensile.")
            return Part(md, figures=[("fig3.png", "Fig 3: dilation, strains, pore pressure and compressive stresses "
                                                  "for Γ̄ = 0.01 … 100 (finite strain)")], data={"gammas": GAMMAS})
        sc = ctx.scene
        units = ctx.units
        backend = _profile_backend(ctx)
        d = profile_task(sc, backend, 1e-8)
        fig3([d], ctx.path("profiles.png"), f"{ctx.spec.label}: {sc.kinematics} strain", damage=_damage(sc),
             units=units)
        ctx.data["profile"] = d
        per = "; ".join(f"{k} = {ctx.show(k, v)}" for k, v in d["periphery"].items())
        rows = [{"R": r, **{k: v[i] for k, v in d["fields"].items()}} for i, r in enumerate(R_PLOT)]
        if units is not None:
            rows = [units.columns(r) for r in rows]
        return Part(f"{backend} at tol 1e-8 (certified ≤ {d['estimate']:.1e} in every quantity). "
                    f"p(0) = {ctx.show('p', d['p0'])}, p(1) = {ctx.show('p', d['p1'])}; periphery maxima: {per}.",
                    figures=[("profiles.png", f"{ctx.spec.label}: profiles in the Fig 3 layout"
                              + (" (R in mm, pressure and stresses in Pa)" if units else ""))],
                    tables=[(ctx.csv("profiles.csv", rows), "the plotted profiles"
                             + (" (dimensionless, and in SI: *_mm, *_Pa)" if units else ""))])


def _profile_backend(ctx):
    """The first of collocation, spectral, fem, fd that the run includes and that serves the scene."""
    from ...api import get_backend
    for b in ("collocation", "spectral", "fem", "fd"):
        if b in ctx.backends and (ctx.scene.kinematics, "steady") in get_backend(b).serves:
            return b
    return ctx.backends[0]


class SmallStrainCounterpart(Section):
    name = "fig7"
    title = "Finite against small strain (Fig 7)"
    needs = "a steady finite-strain scene (its small-strain twin is solved beside it)"
    cost = (0.5, 0.5)

    regime, regime_note = "steady", "small strain only"

    def why_not(self, sc):
        return "the scene is small strain already" if sc.kinematics != "finite" else None

    def build(self, ctx):
        if ctx.paper:
            fin, small = ctx.data["fig3"]["finite"], ctx.data["fig3"]["small"]
            pick = lambda rows: [d for d in rows if d["gamma"] in (0.01, 1.0, 100.0)]
            fig7(pick(fin), pick(small), ctx.path("fig7.png"))
            return Part("Solid: finite strain; dashed: small strain (Appendix B); Γ̄ = 0.01, 1, 100.",
                        figures=[("fig7.png", "Fig 7: stretches and compressive stresses, finite against small strain")])
        sc = ctx.scene
        a = ctx.data.get("profile") or profile_task(sc, _profile_backend(ctx), 1e-8)
        b = profile_task(sc.replace(kinematics="small"), _profile_backend(ctx), 1e-8)
        fig7([a], [b], ctx.path("fig7_scene.png"), damage=_damage(sc), units=ctx.units)
        import numpy as np
        diffs = {k: float(np.max(np.abs(np.array(a["fields"][k]) - np.array(b["fields"][k]))))
                 for k in ("stretch_r", "stretch_t", "compressive_stress_r", "compressive_stress_t")}
        md = ("Largest difference finite − small strain: "
              + ", ".join(f"{k} {ctx.show(k, v, '.3g')}" for k, v in diffs.items()) + ".")
        return Part(md, figures=[("fig7_scene.png", f"{ctx.spec.label}: finite (solid) against small strain (dashed)")])
