"""The claims table: a verdict on every claim of the paper (the verdict functions are
:mod:`edema_verify.report.claims`); claims 8 (tissue size H) and 9 (time scale in seconds)
run their own sweeps with the Table 2 values."""
from __future__ import annotations

import math

import numpy as np

from .. import claims as C
from ..core import Part, Section
from ..tasks import claims_task, fold_free_periphery, tss_task


def claim8_scenes(Hs, K=1e-12, H0=0.01):
    """Table 2 tissue of radius H: Γ = K/H0 (Γ̄ = 1 at H0), K, R_d/H = 0.2 and the dimensional
    Lp (1e-7 damaged, 1e-9 healthy) held fixed."""
    from ...scene import from_dimensional
    from ...scenefile import TABLE2
    out = []
    for H in Hs:
        sc, _ = from_dimensional(H=H, K=K, mu_s=TABLE2["mu_s"], lam_s=TABLE2["lam_s"], Y=TABLE2["Y"],
                                 Lp=(1e-7, 1e-9), Gamma=K / H0, R_damage=(0.2 * H,), name=f"H={H:g} m")
        out.append(sc)
    return out


def claim9_scenes(Ks=(1e-12, 1e-11), Lps=(1e-7, 1e-6), H=0.01):
    """Appendix A's dynamic problem (constant Lp, Γ̄ = ∞) with Table 2's elastic values, over the
    Table 2 ranges of K and of the damaged Lp; returns (label, scene, time scale [s])."""
    from ...scene import from_dimensional
    from ...scenefile import TABLE2
    out = []
    for K in Ks:
        for Lp in Lps:
            sc, scales = from_dimensional(H=H, K=K, mu_s=TABLE2["mu_s"], lam_s=TABLE2["lam_s"], Y=TABLE2["Y"],
                                          Lp=(Lp,), Gamma=math.inf, kinematics="small", regime="dynamic",
                                          t_end=1.0, name="claim9")
            sc = sc.replace(t_end=min(5.0, 50.0 / sc.Lp[0]))
            out.append((f"K={K:g}, Lp={Lp:g} (Lp̄={sc.Lp[0]:.3g})", sc, scales.time))
    return out


class Claims(Section):
    name = "claims"
    title = "Claims of the paper"
    needs = "the paper report (the claims are about the paper's scenes)"
    cost = (1.5, 2.5)
    #: stiff: every k-th of the 18 stiff cases of claim 1; H: tissue sizes of claim 8 (1 … 100 mm)
    sizes = {"quick": {"stiff": 3, "H": 5}, "default": {"stiff": 1, "H": 9}}

    paper_only = "the claims are the paper's (run the report without a scene)"

    def build(self, ctx):
        from ...scene import named_scene
        fin, small = ctx.data["fig3"]["finite"], ctx.data["fig3"]["small"]
        fig4 = sorted(ctx.data["fig4"], key=lambda r: r["gamma"])
        dyn = ctx.data["dynamics"]
        lp_rows = ctx.map(claims_task, ["lp"] * 6, [1e-4, 1e-3, 1e-2, 1e2, 1e3, 1e4])
        g_rows = ctx.map(claims_task, ["gamma"] * 5, [1.0, 1e2, 1e4, 1e6, 1e8])
        stiff = [(Lp, G, Y) for Lp in (1e-6, 1e4, 1e6) for G in (0.0, 1.0, math.inf) for Y in (1.0, 3.0)]
        stiff = stiff[::self.size(ctx)["stiff"]]
        stiff_rows = ctx.map(claims_task, ["stiff"] * len(stiff), stiff)
        rows = []
        maxp = max(max(r["max_p_minus_Y"] for r in stiff_rows), max(max(d["fields"]["p"]) - 1.0 for d in fin + small))
        minp = min(min(r["min_p"] for r in stiff_rows), min(min(d["fields"]["p"]) for d in fin + small))
        rows.append(C.claim1(maxp, minp, len(stiff_rows) + len(fin) + len(small)))
        ratio = max(r["max_p"] / r["Lp"] for r in lp_rows if r["Lp"] <= 1e-2)
        gap = max(1.0 - r["p0"] for r in lp_rows if r["Lp"] >= 1e2)
        rows.append(C.claim2(ratio, gap))
        rows.append(C.claim3([r["gamma"] for r in g_rows], [r["p1"] for r in g_rows]))
        fin = sorted(fin, key=lambda d: d["gamma"])
        gam = [d["gamma"] for d in fin]
        rows.append(C.claim4a(gam, [max(np.max(np.abs(d["fields"]["strain_r"])), np.max(np.abs(d["fields"]["strain_t"])))
                                    for d in fin]))
        rows.append(C.claim4b([r["gamma"] for r in fig4], [r["max_compressive_stress_r"] for r in fig4]))
        rows.append(C.claim4c([d["fields"]["J"][0] for d in fin], [d["fields"]["J"][-1] for d in fin]))
        rows.append(C.claim4d([min(d["fields"]["strain_t"][1:-1]) for d in fin]))
        rows.append(C.claim4e(gam, [d["p0"] for d in fin]))
        early = []
        for r in dyn["fig5"]:
            t, q = np.asarray(r["t"]), np.asarray(r["e0"]) / (r["Lp"] * np.asarray(r["t"]))
            below = t[q < 0.9]
            early.append((r["Lp"], r["early_exact"], float(below[0]) if below.size else float("nan")))
        rows.append(C.claim5(early))
        fits, d6 = dyn["fits"], dyn["fig6"]
        rows.append(C.claim6(fits["low"]["slope"], fits["high"]["slope"],
                             [r["t_ss"] * r["Lp"] for r in d6 if r["Lp"] >= 100], d6[0]["t_ss"],
                             max(abs(r["t_ss"] - r["t_ss_exact"]) / r["t_ss_exact"] for r in d6)))
        diffs = []
        for a, b in zip(sorted(ctx.data["fig3"]["finite"], key=lambda d: d["gamma"]),
                        sorted(small, key=lambda d: d["gamma"])):
            if a["gamma"] in (0.01, 1.0, 100.0):
                for k in ("stretch_r", "stretch_t", "compressive_stress_r", "compressive_stress_t"):
                    x, y = np.asarray(a["fields"][k]), np.asarray(b["fields"][k])
                    diffs.append(float(np.max(np.abs(x - y)) / np.max(np.abs(y - (1.0 if "stretch" in k else 0.0)))))
        smax = max(max(np.max(np.abs(d["fields"]["strain_r"])), np.max(np.abs(d["fields"]["strain_t"]))) for d in fin)
        rows.append(C.claim7(smax, max(diffs)))
        # claim 8: tissue size
        Hs = list(np.logspace(-3, -1, self.size(ctx)["H"]))
        per = ctx.map(fold_free_periphery, claim8_scenes(Hs))
        c8 = [{"H_m": H, **p} for H, p in zip(Hs, per) if p is not None]
        rows.append(C.claim8([r["H_m"] for r in c8], [r["max_compressive_stress_r"] for r in c8],
                             [r["max_stretch_r"] for r in c8]))
        # claim 9: time scale in seconds
        c9 = claim9_scenes()
        tss = ctx.map(tss_task, [sc for _, sc, _ in c9])
        c9_rows = [{"case": lab, "t_ss": t, "time_scale_s": T, "t_ss_s": t * T} for (lab, _, T), t in zip(c9, tss)]
        rows.append(C.claim9([r["t_ss_s"] for r in c9_rows], [r["case"] for r in c9_rows]))
        ctx.data["claims"] = rows
        md = ["| # | the paper says | measured | verdict | evidence |", "|---|---|---|---|---|"]
        md += [f"| {c['claim']} | {c['paper']} | {c['measured']} | **{c['verdict']}** | {c['evidence']} |" for c in rows]
        md += ["", "Claims sweep, stiff cases (fd, tol 1e-6):", "", "| Lp̄ damaged | Γ̄ | Ȳ | max(p − Ȳ) | min p |",
               "|---|---|---|---|---|"]
        md += [f"| {r['Lp']:g} | {r['gamma']:g} | {r['Y']:g} | {r['max_p_minus_Y']:.2e} | {r['min_p']:.2e} |"
               for r in stiff_rows]
        return Part("\n".join(md), tables=[(ctx.csv("claims.csv", rows, ["claim", "paper", "measured", "verdict",
                                                                         "evidence"]), "claims and verdicts"),
                                           (ctx.csv("claim8.csv", c8), "claim 8: periphery maxima against H"),
                                           (ctx.csv("claim9.csv", c9_rows), "claim 9: t_ss in seconds")],
                    data={"claims": rows, "claim8": c8, "claim9": c9_rows})
