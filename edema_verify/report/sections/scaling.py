"""Cost per unknown against N (fd, fem): flat means linear scaling. The report times small sizes
in this process; ``edema-verify bench`` runs them to N = 1e6 (steady) and 1e5 (dynamic) with
memory per unknown, and ``--bench`` shows those."""
from __future__ import annotations

from ..core import Part, Section
from ..figures import scaling_plot


def _fmt_n(x):
    return f"{x:.0e}".replace("e+0", "e")


class Scaling(Section):
    name = "scaling"
    title = "Cost per unknown"
    needs = "the paper report (fig3 steady, fig5 dynamic)"
    cost = (3.0, 6.0)
    #: cells of the steady (fig3) and dynamic (fig5) solves timed
    sizes = {"quick": {"steady": (1e3, 1e4), "dynamic": (1e3,)},
             "default": {"steady": (1e3, 1e4, 3e4), "dynamic": (3e2, 3e3)}}
    bench_study = "scaling"

    paper_only = "measured on the paper's scenes only (cost does not depend on the scene's values)"

    def build(self, ctx):
        from ...benchmarks import scaling
        bench = self.from_bench(ctx)
        if bench is not None:
            rows = bench["rows"]
            where = (f"Measured {ctx.bench.caption('scaling')}: N up to {_fmt_n(max(r['cells'] for r in rows))} "
                     f"cells. Memory: {bench['memory_method']}. Time: {bench['timing_method']}.")
        else:
            size = self.size(ctx)
            backends = [b for b in ("fd", "fem") if b in ctx.backends]
            rows = scaling(backends, size["steady"], size["dynamic"], repeats=1, log=ctx.log, warmup="backend")
            where = (f"Cost per unknown to N = {_fmt_n(max(size['steady']))} cells steady and "
                     f"{_fmt_n(max(size['dynamic']))} dynamic here (one warm-up solve per backend and regime at the "
                     "smallest N, then one timed solve per N, in this process); `edema-verify bench` runs it to 1e6 "
                     "steady and 1e5 dynamic, with the memory per unknown, and `report --bench DIR` shows that run here.")
        mem = all("memory_bytes" in r for r in rows)
        md = [where, "", "| backend | regime | cells | unknowns | time [s] | per unknown [µs] | ratio to the smallest N |"
              + (" memory [MB] | per unknown [bytes] |" if mem else ""),
              "|---|---|---|---|---|---|---|" + ("---|---|" if mem else "")]
        for r in rows:
            base = min(x["per_unknown_s"] for x in rows if x["backend"] == r["backend"] and x["regime"] == r["regime"])
            line = (f"| {r['backend']} | {r['regime']} | {r['cells']} | {r['unknowns']} | {r['time_s']:.3f} | "
                    f"{r['per_unknown_s'] * 1e6:.2f} | {r['per_unknown_s'] / base:.2f} |")
            if mem:
                line += (f" {r['memory_bytes'] / 1e6:.1f}{' (bound)' if r['memory_bound'] else ''} | "
                         f"{r['memory_per_unknown_bytes']:.0f} |")
            md.append(line)
        ctx.data["scaling"] = rows
        scaling_plot(rows, ctx.path("scaling.png"))
        what = ("run time" + (" and peak memory" if mem else "") + " per unknown against cells: steady (solid), "
                "dynamic (dashed)" + (f", {ctx.bench.caption('scaling')}" if bench is not None else ""))
        return Part("\n".join(md), figures=[("scaling.png", what)],
                    tables=[(ctx.csv("scaling.csv", rows), "scaling rows")])
