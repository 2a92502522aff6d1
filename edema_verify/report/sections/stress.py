"""Robustness: the stiff/extreme sweep (paper: a systematic sample of the grid here, the full grid
from ``edema-verify bench``), or a scene's local stiff neighbourhood."""
from __future__ import annotations

from ..core import Part, Section


class Stress(Section):
    name = "stress"
    title = "Stiff and extreme cases"
    needs = "a steady scene (the paper report: the stiff/extreme grid)"
    cost = (4.0, 10.0)
    #: every: every k-th case of the full 300-case grid (paper); k: a scene's parameters × 10^±k
    sizes = {"quick": {"every": 59, "k": 1}, "default": {"every": 23, "k": 2}}
    bench_study = "stress"

    regime, regime_note = "steady", "the sweep is of steady scenes"

    def build(self, ctx):
        from ...stress import TOL, neighbourhood, run_stress, stress_cases, stress_markdown, stress_scene, summarise
        size = self.size(ctx)
        bench = self.from_bench(ctx)
        units = ctx.units
        if bench is not None:
            rows, tol = bench["rows"], bench["tol"]
            what = (f"{'the full stiff/extreme grid' if bench['every'] == 1 else 'a sample of the stiff/extreme grid'} "
                    f"({bench['cases']} cases), {ctx.bench.caption('stress')}")
        elif ctx.paper:
            rows, tol = run_stress(ctx.executor, backends=ctx.backends, progress=True, every=size["every"]), TOL
            n, full = len(stress_cases(every=size["every"])), len(stress_cases())
            what = (f"{n} of the {full} cases of the stiff/extreme grid (one case in {size['every']}, so every shape "
                    f"and both kinematics are represented, each Lp̄ and Γ̄ at least twice); `edema-verify bench` "
                    f"runs all {full}")
        else:
            cases = neighbourhood(ctx.scene, k=size["k"])
            scenes = [sc for _, sc in cases]
            rows, tol = [], TOL
            for (label, _), r in zip(cases, ctx.map(stress_scene, scenes, [ctx.backends] * len(scenes))):
                for x in r:
                    x["case"] = label
                rows += r
            what = f"{len(cases)} neighbours of the scene (each parameter × 10^±{size['k']})"
        summary = summarise(rows)
        ctx.data["stress"] = {"rows": rows, "summary": summary}
        with open(ctx.path("stress.md"), "w") as fh:
            fh.write(stress_markdown(rows, summary, units))
        md = (f"Every backend at tol {tol:g} on {what}. Outcome per case: verified (its own checks passed; compared "
              "in every reported quantity with the best independent answer), failed loudly, or unsupported; a verified "
              "answer off by more than max(10 tol, 3 × its own estimate) in any quantity is a silent wrong answer. "
              "Full table: [stress.md](stress.md).\n\n" + stress_markdown([], summary).split("\n\n")[0])
        flat = [{k: v for k, v in r.items() if k != "effectivities"} for r in rows]
        if units is not None:
            flat = [units.columns(r, keys=("Lp_damaged", "Lp_healthy", "gamma", "Y", "R_damage")) for r in flat]
        return Part(md, tables=[(ctx.csv("stress.csv", flat), "every case and backend"
                                 + (" (scene parameters also in SI: *_Pa, *_mm, *_per_Pa_s, ...)" if units else ""))])
