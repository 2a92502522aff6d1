"""Robustness: the stiff/extreme sweep (paper), or a scene's local stiff neighbourhood."""
from __future__ import annotations

from ..core import Part, Section


class Stress(Section):
    name = "stress"
    title = "Stiff and extreme cases"
    needs = "a steady scene (the paper report: the stiff/extreme grid)"
    cost = (60.0, 125.0)

    regime, regime_note = "steady", "the sweep is of steady scenes"

    def build(self, ctx):
        from ...stress import TOL, neighbourhood, run_stress, stress_markdown, stress_scene, summarise
        if ctx.paper:
            rows = run_stress(ctx.executor, quick=ctx.quick, backends=ctx.backends, progress=True)
            what = f"the {'quick' if ctx.quick else 'full'} stiff/extreme grid"
        else:
            cases = neighbourhood(ctx.scene, k=1 if ctx.quick else 2)
            scenes = [sc for _, sc in cases]
            rows = []
            for (label, _), r in zip(cases, ctx.map(stress_scene, scenes, [ctx.backends] * len(scenes))):
                for x in r:
                    x["case"] = label
                rows += r
            what = f"{len(cases)} neighbours of the scene (each parameter × 10^±{1 if ctx.quick else 2})"
        summary = summarise(rows)
        ctx.data["stress"] = {"rows": rows, "summary": summary}
        with open(ctx.path("stress.md"), "w") as fh:
            fh.write(stress_markdown(rows, summary))
        md = (f"Every backend at tol {TOL:g} on {what}. Outcome per case: verified (its own checks passed; compared "
              "in every reported quantity with the best independent answer), failed loudly, or unsupported; a verified "
              "answer off by more than max(10 tol, 3 × its own estimate) in any quantity is a silent wrong answer. "
              "Full table: [stress.md](stress.md).\n\n" + stress_markdown([], summary).split("\n\n")[0])
        flat = [{k: v for k, v in r.items() if k != "effectivities"} for r in rows]
        return Part(md, tables=[(ctx.csv("stress.csv", flat), "every case and backend")])
