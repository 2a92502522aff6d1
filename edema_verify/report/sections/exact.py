"""Against the closed-form small-strain solution: spectral's exponential convergence (paper), or
every backend's certified answer (a small-strain scene)."""
from __future__ import annotations

import math

import numpy as np

from ..core import Part, Section
from ..figures import spectral_plot

SPECTRAL_N = (4, 8, 12, 16, 20, 24, 32, 48, 64)


class ExactComparison(Section):
    name = "exact"
    title = "Against the exact small-strain solution"
    needs = "a steady small-strain scene without forcing (the closed form of MODEL.md §2)"
    cost = (0.5, 1.0)

    regime, regime_note = "steady", "no closed form"

    def why_not(self, sc):
        return "no closed form: the scene is finite strain" if sc.kinematics != "small" else None

    def build(self, ctx):
        from ...api import get_backend, solve
        from ...benchmarks import true_errors
        from ...exact import exact_solution
        from ...scene import named_scene
        if ctx.paper:
            rows = []
            for g in (0.01, 1.0, 100.0, math.inf):
                sc = named_scene("fig3", kinematics="small", gamma=g)
                ex = exact_solution(sc)
                rows.append({"gamma": g, "N": list(SPECTRAL_N),
                             "error": [max(true_errors(solve(sc, "spectral", n=N), ex, sc).values()) for N in SPECTRAL_N]})
            spectral_plot(rows, ctx.path("spectral_exact.png"))
            md = ["| Γ̄ | " + " | ".join(f"N={n}" for n in SPECTRAL_N) + " |", "|---|" + "---|" * len(SPECTRAL_N)]
            md += [f"| {r['gamma']:g} | " + " | ".join(f"{e:.1e}" for e in r["error"]) + " |" for r in rows]
            return Part("Worst relative error over every reported quantity.\n\n" + "\n".join(md),
                        figures=[("spectral_exact.png", "spectral against the exact small-strain fig3 solution: "
                                                        "error against points per piece")],
                        tables=[(ctx.csv("spectral_exact.csv", [{"gamma": r["gamma"], **dict(zip(map(str, r["N"]), r["error"]))}
                                                                for r in rows]), "spectral errors")])
        sc = ctx.scene
        ex = exact_solution(sc)
        rows = []
        for b in ctx.backends:
            be = get_backend(b)
            if ("small", "steady") not in be.serves:
                continue
            for tol in (1e-6, 1e-9):
                try:
                    s = be.solve(sc, tol=tol)
                except Exception as exc:
                    rows.append({"backend": b, "tol": tol, "error": None, "note": str(exc)[:100]})
                    continue
                t = true_errors(s, ex, sc)
                k = max(t, key=t.get)
                rows.append({"backend": b, "tol": tol, "error": t[k], "worst": k, "estimate": s.error_estimate["relative"],
                             "effectivity": s.error_estimate[k] / max(t[k], 1e-300)})
        md = ["| backend | tol | true error (worst quantity) | estimate | effectivity there |", "|---|---|---|---|---|"]
        for r in rows:
            if r.get("error") is None:
                md.append(f"| {r['backend']} | {r['tol']:g} | failed loudly: {r['note']} | | |")
            else:
                md.append(f"| {r['backend']} | {r['tol']:g} | {r['error']:.2e} ({r['worst']}) | {r['estimate']:.2e} | "
                          f"{r['effectivity']:.2g} |")
        return Part("\n".join(md), tables=[(ctx.csv("exact_comparison.csv", rows), "against the exact solution")])
