"""Error against run time, every backend and the peer (a plain solve_bvp script), with the
certified estimates' effectivity and the peer ratios."""
from __future__ import annotations

from ..core import Part, Section
from ..figures import effectivity_plot, work_precision_plot


def wp_markdown(wp):
    md = [f"Reference: {wp['reference']}. True error: worst over every reported quantity (fields over a dense "
          "probe, periphery maxima, outflow). Effectivity: estimate ÷ true error per quantity (where the true error "
          "is above 100× the reference's error and 1e-12), min / median / max over the quantities. Rows marked * are "
          "below 100× the reference's error (not plotted).", "",
          "| backend | setting | true error (worst quantity) | estimate | effectivity min / med / max | time [s] | "
          "setup [s] | solve [s] | resolution |", "|---|---|---|---|---|---|---|---|---|"]
    for r in wp["rows"]:
        if r.get("error") is None:
            md.append(f"| {r['backend']} | {r['setting']:g} | failed loudly: {r.get('failed', '')} | | | | | | |")
            continue
        e = list((r.get("effectivity") or {}).values())
        es = "—" if not e else f"{min(e):.2g} / {sorted(e)[len(e) // 2]:.2g} / {max(e):.2g}"
        est = "—" if r["estimate"] is None else f"{r['estimate']:.2e}"
        md.append(f"| {r['backend']} | {r['setting']:g} | {r['error']:.2e}{'' if r['resolved'] else ' *'} "
                  f"({r['worst_quantity']}) | {est} | {es} | {r['time_s']:.4f} | {r['setup_s']:.4f} | "
                  f"{r['solve_s']:.4f} | {r['resolution']} |")
    return "\n".join(md)


def _ratio_cell(x):
    if x["ratio"] is None:
        return "not reached" if x["time_s"] is None else "peer did not reach it"
    return f"{x['ratio']:.2f} ({x['time_s'] * 1e3:.1f} ms vs {x['peer_s'] * 1e3:.1f} ms)"


class WorkPrecision(Section):
    name = "work_precision"
    title = "Error against run time"
    needs = "a steady scene"
    cost = (6.0, 25.0)

    regime, regime_note = "steady", "its work-precision is in the dynamic --tol table"

    def build(self, ctx):
        from ...benchmarks import effectivity_summary, peer_ratios, work_precision
        from ...scene import named_scene
        cases = ([("fig3 finite, Γ̄=1", "finite", named_scene("fig3")),
                  ("fig3 small strain, Γ̄=∞", "small", named_scene("fig3", kinematics="small", gamma="inf"))]
                 if ctx.paper else [(ctx.spec.label, "scene", ctx.scene)])
        md, figures, tables, data = [], [], [], {}
        for label, key, sc in cases:
            ctx.log(f"work-precision: {label}")
            wp = work_precision(sc, ctx.backends, repeats=ctx.repeats, quick=ctx.quick, log=ctx.log)
            ratios = peer_ratios(wp["rows"])
            eff = effectivity_summary(wp["rows"])
            data[key] = {**wp, "peer_ratios": ratios, "effectivity": eff}
            work_precision_plot(wp["rows"], ctx.path(f"wp_{key}.png"), f"error against run time: {label}")
            effectivity_plot(wp["rows"], ctx.path(f"effectivity_{key}.png"), f"effectivity of the estimates: {label}")
            figures += [(f"wp_{key}.png", f"{label}: true error (worst quantity) against median run time; dashed: "
                                          "the peer, a plain solve_bvp script"),
                        (f"effectivity_{key}.png", f"{label}: estimate ÷ true error, every quantity of every --tol row")]
            md += [f"### {label}", "", wp_markdown(wp), "",
                   "Peer ratios (least time to reach the accuracy ÷ the peer's):", "",
                   "| backend | ≤ 1e-8 | ≤ 1e-11 |", "|---|---|---|"]
            for b, d in ratios.items():
                md.append(f"| {b} | {_ratio_cell(d['1e-08'])} | {_ratio_cell(d['1e-11'])} |")
            md += ["", "Effectivity per backend (all quantities, all --tol rows): min / median / max; share in [1, 10]:", "",
                   "| backend | min | median | max | n | in [1, 10] |", "|---|---|---|---|---|---|"]
            md += [f"| {b} | {e['min']:.2g} | {e['median']:.2g} | {e['max']:.2g} | {e['n']} | {e['in_1_10']:.0%} |"
                   for b, e in eff.items()]
            md.append("")
            flat = [{k: v for k, v in r.items() if k not in ("true", "estimates", "effectivity")} for r in wp["rows"]]
            tables.append((ctx.csv(f"wp_{key}.csv", flat), f"work-precision rows, {label}"))
        ctx.data["work_precision"] = data
        return Part("\n".join(md), figures=figures, tables=tables, data=data)
