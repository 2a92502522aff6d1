"""Periphery maxima (Fig 4): against Γ̄ for the paper; for a scene, its maxima and, when Γ̄ is
finite, their dependence on Γ̄ around it (Robin content, left out at Γ̄ = ∞)."""
from __future__ import annotations

import math

import numpy as np

from ..core import Part, Section
from ..figures import fig4
from ..tasks import periphery_task


class Periphery(Section):
    name = "periphery"
    title = "Periphery maxima (Fig 4)"
    needs = "a steady scene with a damaged core (the maxima are over R_damage < R ≤ 1)"
    cost = (0.5, 2.0)
    #: points of the Γ̄ sweep: the paper's 1e-2 … 1e2; a scene's Γ̄ × 1e-2 … 1e2
    sizes = {"quick": {"paper": 9, "scene": 5}, "default": {"paper": 41, "scene": 17}}

    regime = "steady"

    def build(self, ctx):
        from ...scene import named_scene
        if ctx.paper:
            g = list(np.logspace(-2, 2, self.size(ctx)["paper"]))
            rows = ctx.map(periphery_task, [named_scene("fig3", gamma=x) for x in g])
            fig4(rows, ctx.path("fig4.png"))
            ctx.data["fig4"] = rows
            return Part("fd at tol 1e-6 (certified in every periphery maximum).",
                        figures=[("fig4.png", "Fig 4: maximum compressive stress (black) and stretch (blue) over "
                                              "0.2 < R ≤ 1 against Γ̄")],
                        tables=[(ctx.csv("fig4.csv", rows), "periphery maxima against Γ̄")])
        sc = ctx.scene
        units = ctx.units
        own = periphery_task(sc, "fd", 1e-8)
        lo = sc.edges[0] if sc.edges else 0.0
        where = f"{lo:g} < R ≤ 1" if units is None else f"{ctx.show('R', lo, '.4g')} < R ≤ {ctx.show('R', 1.0, '.4g')}"
        md = [f"Over {where} (fd, tol 1e-8, certified ≤ {own['estimate']:.1e}):", "",
              "| quantity | value |", "|---|---|"]
        md += [f"| {k} | {ctx.show(k, own[k], '.8g')} |" for k in ("max_compressive_stress_r", "max_compressive_stress_t",
                                                                   "max_stretch_r", "max_stretch_t")]
        si = (lambda rows: rows) if units is None else (lambda rows: [units.columns(r) for r in rows])
        part = Part("\n".join(md), tables=[(ctx.csv("periphery.csv", si([own])), "periphery maxima")])
        if math.isinf(sc.gamma) or sc.gamma == 0.0:
            md.append("")
            md.append("No Γ̄ sweep: Γ̄ = " + ("∞ (Dirichlet p(1) = 0)" if math.isinf(sc.gamma) else "0 (no drainage)"))
            part.markdown = "\n".join(md)
            return part
        g = list(sc.gamma * np.logspace(-2, 2, self.size(ctx)["scene"]))
        rows = ctx.map(periphery_task, [sc.replace(gamma=x) for x in g])
        G = "Γ̄" if units is None else "Γ"
        fig4(rows, ctx.path("periphery_gamma.png"), title=f"{ctx.spec.label}: periphery maxima against {G}",
             ylabel=(f"max compressive stress, ${lo:g}<R\\leq 1$" if units is None else
                     f"max compressive stress, R > {ctx.show('R', lo, '.3g')}"), units=units)
        part.figures.append(("periphery_gamma.png", f"periphery maxima for {G} from {ctx.show('gamma', g[0], '.3g')} "
                                                    f"to {ctx.show('gamma', g[-1], '.3g')}"))
        part.tables.append((ctx.csv("periphery_gamma.csv", si(rows)), "periphery maxima against Γ̄"))
        return part
