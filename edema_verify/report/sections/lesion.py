"""Lesion scenes (the unit ball with lesions of their own Lp̄): every axisymmetric backend's
certified answer, against the exact small-strain reference where there is one, the meridian
colour maps of p, the largest compressive stress and the largest stretch, and, for one lesion
on the axis, where the damage sits as the lesion moves from the centre towards the boundary.
The paper report shows :data:`PAPER_SCENE` (finite strain, one lesion off centre)."""
from __future__ import annotations

import math

import numpy as np

from ..core import Part, Section

_KEYS = ("max_compressive_stress", "max_stretch", "max_compressive_stress_r", "max_compressive_stress_t",
         "max_stretch_r", "max_stretch_t")


#: the lesion scene of the paper report: the paper's Discussion's "local region of damage" placed off centre
PAPER_SCENE = dict(a=0.2, d=0.3, Lp_lesion=10.0, Lp_tissue=0.1, kinematics="finite", gamma=1.0)


class LesionAnswers(Section):
    name = "lesion"
    title = "Lesion scene: certified answers, meridian maps and where the damage sits"
    needs = "a lesion scene (a scene file with [[lesion]] tables) that a backend serves"
    cost = (10.0, 30.0)
    geometries = ("axisymmetric",)
    #: per level: tol per backend, the offsets d of the sweep and of the meridian maps; ``paper``:
    #: the backends and offsets of the paper report's lesion
    sizes = {"quick": {"tol": {"axisym": 1e-2, "axisym-p1": 3e-2}, "d": (0.0, 0.3), "maps": (0.3,),
                       "paper": {"backends": ("axisym",), "d": (0.0, 0.3), "maps": (0.3,)}},
             "default": {"tol": {"axisym": 1e-2, "axisym-p1": 1e-2}, "d": tuple(round(0.1 * i, 10) for i in range(8)),
                         "maps": (0.0, 0.3, 0.6),
                         "paper": {"backends": ("axisym",), "d": (0.0, 0.3, 0.6), "maps": (0.0, 0.3, 0.6)}}}

    def leave_out(self, ctx):
        import importlib.util
        if importlib.util.find_spec("gmsh") is None:
            return "lesion meshes need gmsh, an optional dependency: pip install 'edema-verify[mesh]'"
        if ctx.paper:
            return None
        g = getattr(ctx.scene, "geometry", "radial")
        if g == "radial":
            return "lesion scenes only (the scene is radial)"
        if g not in self.geometries:
            return (f"the scene is {g}: fem3d solves it (`solve --backend fem3d`) at fixed resolution; it has no "
                    f"certified --tol yet (no 3-D gradient recovery), so no section is built from it")
        return None

    def build(self, ctx):
        from ...api import get_backend
        from ...lesions import LesionScene
        from ...report_axisym import meridian_maps
        size = dict(self.size(ctx))
        md, figures, rows, answers = [], [], [], {}
        if ctx.paper:
            sc = LesionScene.off_centre(**PAPER_SCENE, name="off-centre lesion")
            size.update(size["paper"])
            backends = list(size["backends"])
            md.append(f"Beyond the sphere: one lesion (radius a = {PAPER_SCENE['a']:g}, Lp̄ = "
                      f"{PAPER_SCENE['Lp_lesion']:g}) centred at d = {PAPER_SCENE['d']:g} on the z axis, tissue "
                      f"Lp̄ = {PAPER_SCENE['Lp_tissue']:g}, finite strain, Γ̄ = {PAPER_SCENE['gamma']:g} (a scene "
                      f"file with [[lesion]] tables gets this section for its own lesions; `map --offset` sweeps "
                      f"d for many Γ̄ and Lp̄).\n")
        else:
            sc, backends = ctx.scene, ctx.backends
        for b in backends:
            tol = size["tol"].get(b, 1e-2)
            try:
                s = get_backend(b).solve(sc, tol=tol)
            except Exception as exc:               # a loud failure is a row of the table, never a number
                rows.append({"backend": b, "tol": tol, "outcome": f"failed: {str(exc)[:160]}"})
                continue
            answers[b] = s
            per, loc, est = s.periphery(), s.periphery_locations(), s.error_estimate
            row = {"backend": b, "tol": tol, "outcome": "certified", "estimate": est["relative"],
                   "elements": s.resolution.get("elements"), "unknowns": s.resolution.get("unknowns"),
                   "wall_time_s": s.setup_time + s.solve_time, "outflow": s.outflow(),
                   "outflow_err": est["outflow"] * abs(s.outflow())}
            for k in _KEYS:
                row[k], row[k + "_err"] = per[k], est[k] * abs(per[k])
                row[k + "_rho"], row[k + "_z"] = float(np.hypot(loc[k][0], loc[k][1])), float(loc[k][2])
            rows.append(row)
        md.append("Each backend's `--tol` answer (Richardson on nested refinements; errors are the certified "
                  "absolute estimates; maxima over the healthy tissue, with the meridian point (ρ, z) where each "
                  "is reached).\n")
        md.append("| backend | tol | outcome | elements | wall [s] | max compressive stress (at ρ, z) | "
                  "max stretch (at ρ, z) | outflow |")
        md.append("|---|---|---|---|---|---|---|---|")
        for r in rows:
            if r["outcome"] != "certified":
                md.append(f"| {r['backend']} | {r['tol']:g} | {r['outcome']} | | | | | |")
                continue
            cell = lambda k: (f"{ctx.show(k, r[k])} ± {r[k + '_err']:.1e} at "
                              f"({r[k + '_rho']:.3f}, {r[k + '_z']:.3f})")
            md.append(f"| {r['backend']} | {r['tol']:g} | certified ≤ {r['estimate']:.1e} | {r['elements']} | "
                      f"{r['wall_time_s']:.1f} | {cell('max_compressive_stress')} | {cell('max_stretch')} | "
                      f"{ctx.show('outflow', r['outflow'])} ± {r['outflow_err']:.1e} |")
        tables = [(ctx.csv("lesion_answers.csv", rows), "certified answers per backend")]
        if not answers:
            return Part("\n".join(md + ["", "No backend produced a certified answer."]), tables=tables)
        one = len(sc.lesions) == 1 and sc.lesions[0].is_sphere and sc.forcing is None
        if sc.kinematics == "small" and one:
            md += ["", *self._against_exact(sc, ctx, answers)]
            tables.append(("lesion_exact.csv", "true errors against the exact off-centre reference"))
        first = next(iter(answers.values()))
        if not ctx.paper:
            meridian_maps([first], ctx.path("lesion_meridian.png"), titles=[sc.name],
                          suptitle=f"{sc.kinematics} strain, the scene as given ({first.backend}, certified to "
                                   f"{first.error_estimate['relative']:.0e}); ★ = maximum over the healthy tissue")
            figures.append(("lesion_meridian.png", "p, the largest compressive stress and the largest stretch over "
                            "the reference meridian half-disc; lesions outlined, the maxima over the healthy tissue "
                            "marked (dimensionless: lengths in H, p and stresses in λ_s + 2μ_s)"))
        if one:
            own = answers.get("axisym")
            solved = {} if own is None or own.error_estimate["relative"] > 1e-2 else {sc.lesions[0].centre[2]: own}
            more, figs, tab = self._offsets(sc, ctx, size, solved)
            md += ["", *more]
            figures += figs
            tables += tab
        return Part("\n".join(md), figures=figures, tables=tables, data={"answers": rows})

    def _against_exact(self, sc, ctx, answers):
        from ...exact_offcentre import ExactOffCentre
        from ... import physics3d
        from ...quantities import Quantities, _scales, probe, relative_differences, steady_quantities
        ex = ExactOffCentre.from_scene(sc)
        out, rows = [], []
        for b, s in answers.items():
            X = probe(s)
            q = steady_quantities(s, X)
            e = ex.eval_cartesian(X)
            F = physics3d.derived(X, e["u"], e["grad_u"], e["p"], sc.lam, sc.mu, "small")
            fields = {k: np.asarray(F[k]) for k in q.fields}
            scalars = {"outflow": float(ex.outflow())}
            d = relative_differences(Quantities(q.fields, {"outflow": q.scalars["outflow"]}, q.scales),
                                     Quantities(fields, scalars, _scales(fields, scalars)))
            for k, v in d.items():
                est = s.error_estimate[k]
                rows.append({"backend": b, "quantity": k, "true_error": v, "estimate": est,
                             "effectivity": est / v if v > 0 else math.inf})
        ctx.csv("lesion_exact.csv", rows)
        eff = [r["effectivity"] for r in rows if math.isfinite(r["effectivity"])]
        bad = [r for r in rows if r["true_error"] > r["estimate"]]
        out.append("Against the exact off-centre small-strain reference (Legendre series about both centres, "
                   "its own truncation estimate far below these errors): relative true error over the probe "
                   "(every element's nodes and interior points) and of the outflow, the certified estimate, and "
                   "their ratio (effectivity = estimate ÷ true error).\n")
        out.append("| backend | quantity | true error | estimate | effectivity |")
        out.append("|---|---|---|---|---|")
        for r in rows:
            out.append(f"| {r['backend']} | {r['quantity']} | {r['true_error']:.2e} | {r['estimate']:.2e} | "
                       f"{r['effectivity']:.2f} |")
        if eff:
            out.append(f"\nEffectivity: median {float(np.median(eff)):.2f}, range {min(eff):.2f}–{max(eff):.2f}; "
                       + ("every estimate holds." if not bad else
                          f"**{len(bad)} estimates below the true error**: "
                          + ", ".join(f"{r['backend']} {r['quantity']}" for r in bad) + "."))
        return out

    def _offsets(self, sc, ctx, size, solved):
        """The scene's lesion moved along z: meridian maps and the maxima against d (``solved``:
        answers already certified to 1e-2, by offset d, reused)."""
        from ...backends.axisym import AxisymBackend
        from ...damage_offcentre import dominance, markdown_table, offcentre_row, offcentre_scene, row_of
        from ...report_axisym import maxima_against_d, meridian_maps
        L = sc.lesions[0]
        a = L.radius
        kw = dict(a=a, Lp_tissue=sc.Lp_tissue, lam=sc.lam, mu=sc.mu, Y=sc.Y)
        be = AxisymBackend(2)

        def answer(d):
            if d not in solved:
                solved[d] = be.solve(offcentre_scene(d, sc.gamma, L.Lp, sc.kinematics, **kw), tol=1e-2)
            return solved[d]
        rows = []
        for d in (d for d in size["d"] if d + a < 0.95):
            rows.append(offcentre_row(0.0, sc.gamma, L.Lp, 1e-2, sc.kinematics, be, **kw) if d == 0.0
                        else row_of(answer(d), d, sc.gamma, L.Lp, 1e-2))
        rows = dominance(rows)
        maxima_against_d(rows, ctx.path("lesion_offsets.png"),
                         title=f"the lesion (a = {a:g}, Lp̄ = {L.Lp:g}) moved along z: maxima over the healthy tissue")
        ds = [d for d in size["maps"] if d + a < 0.95]
        sols = [answer(d) for d in ds]
        meridian_maps(sols, ctx.path("lesion_offsets_meridian.png"), titles=[f"d = {d:g}" for d in ds],
                      suptitle=f"{sc.kinematics} strain, a = {a:g}, Γ̄ = {sc.gamma:g}, Lp̄ lesion = {L.Lp:g}, "
                               f"tissue {sc.Lp_tissue:g} (axisym P2, certified to 1e-2; ★ = maximum in the tissue)")
        grows = [r for r in rows if r["dominant"] not in (None, "reference")]
        verdict = ""
        if grows:
            far = max(grows, key=lambda r: r["d"])
            verdict = (f"At d = {far['d']:g} the compressive stress is {far['compression_vs_centred']:.3f}× its "
                       f"centred value and the strain {far['stretch_vs_centred']:.3f}×: "
                       f"{far['dominant']} grows more as the lesion moves out.")
        md = ["The same lesion moved along the axis (d = distance of its centre from the ball's centre; d = 0 "
              "from the radial spectral twin), axisym P2 certified to 1e-2. \"where\" classes the point: nearer "
              "the outer surface, or on the lesion's boundary side, centre side or flank.\n",
              markdown_table(rows), "", verdict]
        figs = [("lesion_offsets_meridian.png", "meridian maps with the lesion at " + ", ".join(f"d = {d:g}" for d in ds)),
                ("lesion_offsets.png", "largest compressive stress and largest strain in the healthy tissue "
                                       "against the offset d, and each relative to the centred lesion; the "
                                       "marker says where the maximum lies")]
        return md, figs, [(ctx.csv("lesion_offsets.csv", rows), "maxima against the offset d")]
