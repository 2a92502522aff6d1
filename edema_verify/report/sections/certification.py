"""The certified-output tables: per quantity, true error, estimate and effectivity at --tol 1e-6,
1e-8, 1e-10 (steady), and the dynamic --tol table against the Laplace reference."""
from __future__ import annotations

from ..core import Part, Section

TOLS = (1e-6, 1e-8, 1e-10)
SHOWN = ("p", "u", "J", "strain_r", "strain_t", "compressive_stress_r", "compressive_stress_t",
         "max_compressive_stress_r", "max_compressive_stress_t", "max_stretch_r", "max_stretch_t", "outflow")


class Certification(Section):
    name = "certification"
    title = "Certified outputs: per-quantity error, estimate and effectivity"
    needs = "the work-precision runs (steady scenes)"
    cost = (0.1, 0.1)
    #: the --tol rows shown
    sizes = {"quick": {"tols": (1e-6, 1e-8)}, "default": {"tols": TOLS}}

    regime = "steady"

    def build(self, ctx):
        wp = ctx.data.get("work_precision", {})
        md, rows_out = [], []
        tols = self.size(ctx)["tols"]
        for key, d in wp.items():
            md += [f"### {key}", "", "Each cell: true error / estimate / effectivity (— where the true error is below "
                   "100× the reference's error or 1e-12: no effectivity).", "",
                   "| backend | tol | time [s] | " + " | ".join(SHOWN) + " |", "|---|---|---|" + "---|" * len(SHOWN)]
            for r in d["rows"]:
                if r["kind"] != "tol" or r.get("error") is None or r["setting"] not in tols:
                    continue
                cells = []
                for k in SHOWN:
                    e, t, f = r["estimates"].get(k), r["true"][k], r["effectivity"].get(k)
                    cells.append(f"{t:.1e} / {e:.1e} / {'—' if f is None else format(f, '.2g')}")
                    rows_out.append({"case": key, "backend": r["backend"], "tol": r["setting"], "quantity": k,
                                     "true_error": t, "estimate": e, "effectivity": f, "time_s": r["time_s"]})
                md.append(f"| {r['backend']} | {r['setting']:g} | {r['time_s']:.4f} | " + " | ".join(cells) + " |")
            md.append("")
        return Part("\n".join(md), tables=[(ctx.csv("certification.csv", rows_out), "per-quantity certification rows")])


class DynamicCertification(Section):
    name = "dynamic_certification"
    title = "Dynamic --tol against the Laplace reference"
    needs = "dynamic backends (fig5, constant Lp̄, Γ̄ = ∞: the Laplace-space reference)"
    cost = (6.0, 11.0)
    #: tols: the --tol rows; every: every k-th of each backend's fixed dynamic grids (paper report);
    #: repeats: timed runs per fixed grid (one warm-up per backend); rtols: the integrator-tolerance table
    sizes = {"quick": {"tols": (1e-4,), "every": 3, "repeats": 1, "rtols": (1e-4, 1e-8)},
             "default": {"tols": (1e-4, 1e-6), "every": 3, "repeats": 1, "rtols": (1e-4, 1e-7, 1e-10)}}

    regime = "dynamic"

    def why_not(self, sc):
        if len(sc.Lp) != 1 or sc.gamma != float("inf"):
            return "no Laplace reference for this scene (it needs constant Lp̄ and Γ̄ = ∞)"
        return None

    def build(self, ctx):
        from ...benchmarks import dynamic_certification
        Lp = 1.0 if ctx.paper else ctx.scene.Lp[0]
        size = self.size(ctx)
        rows = dynamic_certification([b for b in ctx.backends], size["tols"], Lp=Lp, log=ctx.log)
        md = ["fig5 (Lp̄ = %g, Γ̄ = ∞, t_end = 1), times 1e-3, 1e-2, 0.1, 1. True errors: p over r ∈ [0, 0.95] (Talbot "
              "inversion), e(0, t), t_ss; estimates: the certified p and J fields (over all r, so ≥ the error anywhere) "
              "and t_ss." % Lp, "",
              "| backend | tol | time [s] | cells | rtol | p true / est | e(0,t) true / J est | t_ss true / est "
              "(effectivity) |", "|---|---|---|---|---|---|---|---|"]
        for r in rows:
            if "failed" in r:
                md.append(f"| {r['backend']} | {r['tol']:g} | failed loudly: {r['failed']} | | | | | |")
                continue
            md.append(f"| {r['backend']} | {r['tol']:g} | {r['time_s']:.2f} | {r['cells']} | {r['rtol']:.1e} | "
                      f"{r['p0_error']:.1e} / {r['p_estimate']:.1e} | {r['e0_error']:.1e} / {r['J_estimate']:.1e} | "
                      f"{r['t_ss_error']:.1e} / {r['t_ss_estimate']:.1e} ({r['t_ss_effectivity']:.2g}) |")
        ctx.data["dynamic_certification"] = rows
        part = Part("\n".join(md), tables=[(ctx.csv("dynamic_certification.csv", rows), "dynamic --tol rows")])
        if ctx.paper:
            self._fixed(ctx, part, size)
        return part

    def _fixed(self, ctx, part, size):
        """Fixed-grid work-precision (rtol 1e-10: space dominates) and the integrator-tolerance table."""
        import numpy as np
        from ...api import get_backend
        from ...benchmarks import timed
        from ...exact import LaplaceReference
        from ...scene import named_scene
        from ...studies import time_convergence_study
        from ..figures import work_precision_plot
        t = np.array([1e-3, 1e-2, 0.1, 1.0])
        ref = LaplaceReference(1.0)
        pe, ee = ref.p0(t), ref.e0(t)
        sc = named_scene("fig5", Lp=1.0, t_end=1.0)
        rows = []
        for name in ctx.backends:
            be = get_backend(name)
            if ("small", "dynamic") not in be.serves:
                continue
            grids = be.dynamic_settings[::size["every"]]
            be.solve(sc, n=grids[0], rtol=1e-10)              # the backend's one warm-up
            for n in grids:
                sol, wall = timed(lambda: be.solve(sc, n=n, rtol=1e-10), size["repeats"], warmup=False)
                p, e = sol.centre(t)
                err = max(float(np.max(np.abs(p - pe) / np.abs(pe))), float(np.max(np.abs(e - ee) / np.abs(ee))))
                rows.append({"backend": name, "n": n, "error": err, "time_s": wall, "setup_s": sol.setup_time,
                             "solve_s": sol.solve_time, "steps": sol.steps})
        work_precision_plot(rows, ctx.path("wp_dynamic.png"), "fig5 dynamics: p(0,t), e(0,t) against Laplace",
                            timing=f"{size['repeats']} run(s) after one warm-up per backend",
                            ylabel="worst relative error of p(0, t), e(0, t), t = 1e-3 … 1")
        part.figures.append(("wp_dynamic.png", "dynamic work-precision at fixed grids, rtol 1e-10"))
        part.tables.append((ctx.csv("wp_dynamic.csv", rows), "dynamic work-precision rows"))
        md = ["", f"Fixed grids at rtol 1e-10 (space dominates; one grid in {size['every']} of each backend's list, "
              f"one warm-up solve per backend, then each grid timed {size['repeats']}×): worst relative error of "
              "p(0, t), e(0, t) at t = 1e-3 … 1 against the Laplace reference.", "",
              "| backend | n | error | time [s] | BDF steps |", "|---|---|---|---|---|"]
        md += [f"| {r['backend']} | {r['n']} | {r['error']:.2e} | {r['time_s']:.3f} | {r['steps']} |" for r in rows]
        rtols = size["rtols"]
        md += ["", "Integrator tolerance on a fixed grid (manufactured `dynamic-robin-jump`): time error against the "
               "same grid at rtol 1e-12; total error against the manufactured solution.", "",
               "| backend | rtol | time error | total error | time [s] | BDF steps |", "|---|---|---|---|---|---|"]
        for b in [x for x in ("fd", "fem") if x in ctx.backends]:
            st = time_convergence_study(b, "dynamic-robin-jump", n=40 if b == "fem" else 160, rtols=rtols)
            md += [f"| {b} | {r['rtol']:g} | {r['time_error']:.2e} | {r['total_error']:.2e} | {r['wall_s']:.3f} | "
                   f"{r['steps']} |" for r in st.rows]
        part.markdown += "\n".join(md)
