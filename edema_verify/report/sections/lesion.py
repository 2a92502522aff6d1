"""Lesion scenes (the unit ball with lesions of their own Lp̄): every axisymmetric backend's
certified answer, against the exact small-strain reference where there is one, the meridian
colour maps of p, the largest compressive stress and the largest stretch, and, for one lesion
on the axis, where the damage sits as the lesion moves from the centre towards the boundary."""
from __future__ import annotations

import math

import numpy as np

from ..core import Part, Section

_KEYS = ("max_compressive_stress", "max_stretch", "max_compressive_stress_r", "max_compressive_stress_t",
         "max_stretch_r", "max_stretch_t")


class LesionAnswers(Section):
    name = "lesion"
    title = "Lesion scene: certified answers, meridian maps and where the damage sits"
    needs = "a lesion scene (a scene file with [[lesion]] tables) that a backend serves"
    cost = (25.0, 90.0)
    geometries = ("axisymmetric",)
    sizes = {"quick": {"tol": {"axisym": 1e-2, "axisym-p1": 3e-2}, "d": (0.0, 0.3), "maps": (0.0, 0.3)},
             "default": {"tol": {"axisym": 1e-2, "axisym-p1": 1e-2}, "d": tuple(round(0.1 * i, 10) for i in range(8)),
                         "maps": (0.0, 0.3, 0.6)}}

    def leave_out(self, ctx):
        if ctx.paper:
            return "lesion scenes only (a --scene-file with [[lesion]] tables)"
        g = getattr(ctx.scene, "geometry", "radial")
        if g == "radial":
            return "lesion scenes only (the scene is radial)"
        if g not in self.geometries:
            return (f"the scene is {g}: fem3d solves it (`solve --backend fem3d`) at fixed resolution; it has no "
                    f"certified --tol yet (no 3-D gradient recovery), so no section is built from it")
        return None

    def build(self, ctx):
        from ...api import get_backend
        from ...report_axisym import meridian_maps
        sc, size = ctx.scene, self.size(ctx)
        md, figures, rows, answers = [], [], [], {}
        for b in ctx.backends:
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
            md += ["", *self._against_exact(ctx, answers)]
            tables.append(("lesion_exact.csv", "true errors against the exact off-centre reference"))
        first = next(iter(answers.values()))
        meridian_maps([first], ctx.path("lesion_meridian.png"), titles=[sc.name],
                      suptitle=f"{sc.kinematics} strain, the scene as given ({first.backend}, certified to "
                               f"{first.error_estimate['relative']:.0e}); ★ = maximum over the healthy tissue")
        figures.append(("lesion_meridian.png", "p, the largest compressive stress and the largest stretch over "
                        "the reference meridian half-disc; lesions outlined, the maxima over the healthy tissue "
                        "marked (dimensionless: lengths in H, p and stresses in λ_s + 2μ_s)"))
        if one:
            more, figs, tab = self._offsets(ctx, size)
            md += ["", *more]
            figures += figs
            tables += tab
        return Part("\n".join(md), figures=figures, tables=tables, data={"answers": rows})

    def _against_exact(self, ctx, answers):
        from ...exact_offcentre import ExactOffCentre
        from ... import physics3d
        from ...quantities import Quantities, _scales, probe, relative_differences, steady_quantities
        sc = ctx.scene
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

    def _offsets(self, ctx, size):
        """The scene's lesion moved along z: meridian maps and the maxima against d."""
        from ...backends.axisym import AxisymBackend
        from ...damage_offcentre import markdown_table, offcentre_rows
        from ...report_axisym import maxima_against_d, meridian_maps
        sc = ctx.scene
        L = sc.lesions[0]
        a = L.radius
        kw = dict(a=a, Lp_tissue=sc.Lp_tissue, lam=sc.lam, mu=sc.mu, Y=sc.Y)
        d_values = [d for d in size["d"] if d + a < 0.95]
        be = AxisymBackend(2)
        rows = offcentre_rows(d_values=d_values, gammas=(sc.gamma,), Lp_lesions=(L.Lp,), tol=1e-2,
                              kinematics=sc.kinematics, backend=be, **kw)
        maxima_against_d(rows, ctx.path("lesion_offsets.png"),
                         title=f"the lesion (a = {a:g}, Lp̄ = {L.Lp:g}) moved along z: maxima over the healthy tissue")
        from ...damage_offcentre import offcentre_scene
        ds = [d for d in size["maps"] if d + a < 0.95]
        sols = [be.solve(offcentre_scene(d, sc.gamma, L.Lp, sc.kinematics, **kw), tol=1e-2) for d in ds]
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
