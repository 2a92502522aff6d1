"""Cost per unknown against N (fd, fem): flat means linear scaling."""
from __future__ import annotations

from ..core import Part, Section
from ..figures import scaling_plot


class Scaling(Section):
    name = "scaling"
    title = "Cost per unknown"
    needs = "the paper report (fig3 steady, fig5 dynamic)"
    cost = (30.0, 510.0)

    paper_only = "measured on the paper's scenes only (cost does not depend on the scene's values)"

    def build(self, ctx):
        from ...benchmarks import scaling
        steady = (1e3, 1e4, 1e5) if ctx.quick else (1e3, 1e4, 1e5, 1e6)
        dynamic = (1e3, 1e4) if ctx.quick else (1e3, 1e4, 1e5)
        backends = [b for b in ("fd", "fem") if b in ctx.backends]
        rows = scaling(backends, steady, dynamic, repeats=1, log=ctx.log)
        scaling_plot(rows, ctx.path("scaling.png"))
        md = ["| backend | regime | cells | unknowns | time [s] | per unknown [µs] | ratio to the smallest N |",
              "|---|---|---|---|---|---|---|"]
        for r in rows:
            base = min(x["per_unknown_s"] for x in rows if x["backend"] == r["backend"] and x["regime"] == r["regime"])
            md.append(f"| {r['backend']} | {r['regime']} | {r['cells']} | {r['unknowns']} | {r['time_s']:.3f} | "
                      f"{r['per_unknown_s'] * 1e6:.2f} | {r['per_unknown_s'] / base:.2f} |")
        ctx.data["scaling"] = rows
        return Part("\n".join(md), figures=[("scaling.png", "run time per unknown against cells: steady (solid), "
                                                            "dynamic (dashed)")],
                    tables=[(ctx.csv("scaling.csv", rows), "scaling rows")])
