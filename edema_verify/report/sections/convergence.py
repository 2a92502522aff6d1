"""Observed orders on manufactured solutions: every backend × case (paper), or a manufactured case
on the scene's own layering, kinematics and parameters."""
from __future__ import annotations

from ..core import Part, Section
from ..tasks import conv_figure, convergence_task


class Convergence(Section):
    name = "convergence"
    title = "Convergence on manufactured solutions"
    needs = "backends with a declared order (a manufactured case is built on the scene's layering)"
    cost = (6.0, 10.0)
    #: the manufactured cases of the paper report (None: every case; ``edema-verify convergence`` runs them all)
    sizes = {"quick": {"cases": ("finite-smooth", "small-smooth")},
             "default": {"cases": ("finite-smooth", "finite-jump", "small-smooth", "small-jump", "dynamic-robin-jump")}}

    def build(self, ctx):
        from ...manufactured import cases
        from ...plots import convergence_plot
        from ...studies import convergence_markdown, convergence_study, supported_pairs
        keep = self.size(ctx)["cases"]
        if ctx.paper:
            jobs = [(b, c, c) for b, c in supported_pairs(ctx.backends) if keep is None or c in keep]
            ctx.log(f"convergence: {len(jobs)} studies on the pool")
            by_case = {}
            for b, c, _ in jobs:
                by_case.setdefault(c, []).append(b)
            names = sorted(by_case, key=lambda c: c not in cases.dynamic_names())     # the slow ones first
            done = dict(zip(names, ctx.map(convergence_task, [by_case[c] for c in names], names,
                                           [ctx.out] * len(names))))
            studies = [done[c][by_case[c].index(b)] for b, c, _ in jobs]
        else:
            sc = ctx.scene
            case = cases.dynamic_case_for_scene(sc) if sc.regime == "dynamic" else cases.case_for_scene(sc)
            from ...api import get_backend
            jobs = [(b, case, "scene") for b in ctx.backends
                    if (sc.kinematics, sc.regime) in get_backend(b).serves]
            studies = []
            for b, c, tag in jobs:         # a case built on the scene: solved here (it need not pickle)
                ctx.log(f"convergence: {b} on the scene's manufactured case")
                studies.append(convergence_study(b, c))
                convergence_plot(studies[-1], ctx.path(conv_figure(b, tag)))
        rows, figures = [], []
        for (b, _, tag), st in zip(jobs, studies):
            figures.append((conv_figure(b, tag), f"{b} on {st.case}: errors against h with fitted orders"))
            rows += st.table_rows()
        md = convergence_markdown(rows)
        if ctx.paper and keep is not None:
            left = sorted({c for _, c in supported_pairs(ctx.backends)} - set(keep))
            if left:
                md = (f"Manufactured cases {', '.join(keep)}; left out here: {', '.join(left)} "
                      "(`edema-verify convergence` runs every case).\n\n" + md)
        if not ctx.paper:
            md = (f"Manufactured fields (sympy forcing from the physics core) on the scene's layering "
                  f"{list(ctx.scene.edges)} with Lp̄ = {list(ctx.scene.Lp)}"
                  + (" (dimensionless: manufactured fields are not physical ones)" if ctx.units else "")
                  + ".\n\n" + md)
        ctx.data["convergence"] = rows
        flat = [{k: v for k, v in r.items() if k not in ("errors", "pairwise")} for r in rows]
        return Part(md, figures=figures, tables=[(ctx.csv("convergence.csv", flat), "observed orders")])
