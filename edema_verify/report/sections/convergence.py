"""Observed orders on manufactured solutions: every backend × case (paper), or a manufactured case
on the scene's own layering, kinematics and parameters."""
from __future__ import annotations

from ..core import Part, Section


class Convergence(Section):
    name = "convergence"
    title = "Convergence on manufactured solutions"
    needs = "backends with a declared order (a manufactured case is built on the scene's layering)"
    cost = (12.0, 25.0)

    def build(self, ctx):
        from ...manufactured import cases
        from ...plots import convergence_plot
        from ...studies import convergence_markdown, convergence_study, supported_pairs
        if ctx.paper:
            keep = set(cases.names()[:3] + ["dynamic-robin-jump"]) if ctx.quick else None
            pairs = [(b, c) for b, c in supported_pairs(ctx.backends) if keep is None or c in keep]
            jobs = [(b, c, c) for b, c in pairs]
        else:
            sc = ctx.scene
            case = cases.dynamic_case_for_scene(sc) if sc.regime == "dynamic" else cases.case_for_scene(sc)
            from ...api import get_backend
            jobs = [(b, case, "scene") for b in ctx.backends
                    if (sc.kinematics, sc.regime) in get_backend(b).serves]
        rows, figures = [], []
        for b, c, tag in jobs:
            ctx.log(f"convergence: {b} on {tag}")
            st = convergence_study(b, c)
            fname = f"conv_{b.replace(':', '_')}_{tag}.png"
            convergence_plot(st, ctx.path(fname))
            figures.append((fname, f"{b} on {st.case}: errors against h with fitted orders"))
            rows += st.table_rows()
        md = convergence_markdown(rows)
        if not ctx.paper:
            md = (f"Manufactured fields (sympy forcing from the physics core) on the scene's layering "
                  f"{list(ctx.scene.edges)} with Lp̄ = {list(ctx.scene.Lp)}.\n\n" + md)
        ctx.data["convergence"] = rows
        flat = [{k: v for k, v in r.items() if k not in ("errors", "pairwise")} for r in rows]
        return Part(md, figures=figures, tables=[(ctx.csv("convergence.csv", flat), "observed orders")])
