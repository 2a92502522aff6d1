"""Cross-backend comparison in every reported quantity (steady), and of the dynamic backends."""
from __future__ import annotations

import numpy as np

from ..core import Part, Section

KEYS_SHOWN = ("p", "u", "J", "strain_r", "strain_t", "compressive_stress_r", "compressive_stress_t",
              "max_compressive_stress_r", "max_stretch_r", "outflow")


def _steady_table(ctx, scene, label, tol):
    from ...benchmarks import compare_steady
    rows, unsupported, failed = compare_steady(scene, ctx.backends, tol, extra_probe=np.linspace(0, 1, 2001))
    notes = ([f"{label}, {b}: left out ({m})" for b, m in unsupported.items()]
             + [f"{label}, {b}: failed loudly ({m[:120]})" for b, m in failed.items()])
    return [{"scene": label, **r} for r in rows], notes


class Comparison(Section):
    name = "comparison"
    title = "Cross-backend comparison, every reported quantity"
    needs = "a steady scene and at least two backends that serve it"
    cost = (1.0, 1.5)

    regime, regime_note = "steady", "see the dynamic comparison"

    def build(self, ctx):
        from ...benchmarks import paper_steady_cases
        cases = ([(label, sc) for label, _, sc in paper_steady_cases()] if ctx.paper else [(ctx.spec.label, ctx.scene)])
        rows, notes = [], []
        for label, sc in cases:
            r, n = _steady_table(ctx, sc, label, 1e-8)
            rows += r
            notes += n
        md = ["Each backend at tol 1e-8; relative differences per quantity (scale convention: edema_verify/norms.py); "
              "'within' = the difference is within the sum of the two certified estimates.", "",
              "| scene | a | b | worst | within | " + " | ".join(KEYS_SHOWN) + " |",
              "|---|---|---|---|---|" + "---|" * len(KEYS_SHOWN)]
        for r in rows:
            md.append(f"| {r['scene']} | {r['a']} | {r['b']} | {r['max']:.1e} | {'yes' if r['within_estimates'] else '**no**'} | "
                      + " | ".join(f"{r[k]:.1e}" for k in KEYS_SHOWN) + " |")
        md += [""] + [f"* {n}" for n in notes]
        ctx.data["comparison"] = rows
        return Part("\n".join(md), tables=[(ctx.csv("comparison.csv", rows), "pairwise differences per quantity")])


DYN_TIMES = np.array([1e-3, 1e-2, 0.1, 1.0])


class DynamicComparison(Section):
    name = "dynamic_comparison"
    title = "Dynamic comparison (fd against fem, and the Laplace reference)"
    needs = "a dynamic scene (the paper report: fig5 and a layered Robin scene)"
    cost = (1.5, 3.0)
    #: fd cells and fem P2 elements of the compared solves (rtol 1e-10)
    sizes = {"quick": {"fd": 800, "fem": 100}, "default": {"fd": 3200, "fem": 200}}

    regime = "dynamic"

    def build(self, ctx):
        from ...api import solve
        from ...exact import LaplaceReference
        from ...norms import field_scale
        from ...scene import named_scene
        if ctx.paper:
            scenes = [("fig5, Lp̄=1, Γ̄=∞", named_scene("fig5", Lp=1.0, t_end=1.0)),
                      ("layered Lp̄ = 10 / 0.1, Γ̄ = 2", named_scene("fig5").replace(gamma=2.0, edges=(0.2,),
                                                                                     Lp=(10.0, 0.1), t_end=1.0))]
        else:
            scenes = [(ctx.spec.label, ctx.scene)]
        rows = []
        n_fd, n_fem = self.size(ctx)["fd"], self.size(ctx)["fem"]
        for label, sc in scenes:
            times = DYN_TIMES * sc.t_end
            R = np.linspace(0, 1, 401)
            ev = {"fd": solve(sc, "fd", n=n_fd, rtol=1e-10).eval(R, times),
                  "fem": solve(sc, "fem", n=n_fem, rtol=1e-10).eval(R, times)}
            d = {k: float(np.max(np.abs(ev["fd"][k] - ev["fem"][k]))) / field_scale(ev["fem"][k], ev["fem"]["p"])
                 for k in ("p", "u", "e")}
            rows.append({"scene": label, "a": f"fd n={n_fd}", "b": f"fem P2 n={n_fem}", **d})
            if len(sc.Lp) == 1 and np.isinf(sc.gamma) and not sc.forced:
                ref = LaplaceReference(sc.Lp[0], sc.Y, sc.lam, sc.mu)
                pe, ee = ref.p0(times), ref.e0(times)
                for b in ("fd", "fem"):
                    rows.append({"scene": label, "a": b, "b": "Laplace exact",
                                 "p": float(np.max(np.abs(ev[b]["p"][:, 0] - pe)) / np.max(np.abs(pe))),
                                 "u": None, "e": float(np.max(np.abs(ev[b]["e"][:, 0] - ee)) / np.max(np.abs(ee)))})
        md = [f"Fields over r ∈ [0, 1] at t = {', '.join(f'{x:g}' for x in DYN_TIMES)} × t_end, rtol 1e-10; against "
              "the Laplace reference: the centre values p(0, t), e(0, t).", "",
              "| scene | a | b | p | u | e = ∇·u |", "|---|---|---|---|---|---|"]
        f = lambda v: "—" if v is None else f"{v:.2e}"
        md += [f"| {r['scene']} | {r['a']} | {r['b']} | {f(r['p'])} | {f(r['u'])} | {f(r['e'])} |" for r in rows]
        return Part("\n".join(md), tables=[(ctx.csv("dynamic_comparison.csv", rows), "dynamic differences")])
