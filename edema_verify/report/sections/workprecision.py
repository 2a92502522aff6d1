"""Error against run time, every backend and the peer (a plain solve_bvp script), with the
certified estimates' effectivity and the peer ratios (true error in p and u, the headline; and
in every reported quantity)."""
from __future__ import annotations

import math

from ..core import Part, Section
from ..figures import effectivity_plot, work_precision_plot


def _num(v, fmt):
    return "—" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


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
        md.append(f"| {r['backend']} | {r['setting']:g} | {r['error']:.2e}{'' if r['resolved'] else ' *'} "
                  f"({r['worst_quantity']}) | {_num(r['estimate'], '.2e')} | {es} | {r['time_s']:.4f} | "
                  f"{_num(r['setup_s'], '.4f')} | {_num(r['solve_s'], '.4f')} | {r['resolution']} |")
    return "\n".join(md)


def _ratio_cell(x):
    if x["ratio"] is None:
        return "not reached" if x["time_s"] is None else "peer did not reach it"
    return f"{x['ratio']:.2f} ({x['time_s'] * 1e3:.1f} ms vs {x['peer_s'] * 1e3:.1f} ms)"


def ratio_markdown(ratios, eff):
    """The peer ratios (p and u; every quantity) and the effectivity per backend, one table."""
    from ...benchmarks import RATIO_TARGETS
    t = [f"{x:g}" for x in RATIO_TARGETS]
    md = ["Peer ratios: the backend's least median time on its `--tol` path to a true error ≤ the target ÷ the "
          "peer's least median time to the same (the peer at its best tol: the fastest of its settings, tol 1e-3 … "
          "1e-10 one per decade, whose true error meets the target), both timed in this process. **p, u**: the true "
          "error in p and u (the headline metric); **every**: in every reported quantity. Effectivity: every "
          "quantity of every `--tol` row; share in [1, 10].", "",
          "| backend | " + " | ".join(f"p, u ≤ {x}" for x in t) + " | " + " | ".join(f"every ≤ {x}" for x in t)
          + " | effectivity min / median / max | n | in [1, 10] |", "|---|" + "---|" * (2 * len(t) + 3)]
    for b in dict.fromkeys(list(ratios["p_u"]) + list(eff)):
        cells = [_ratio_cell(ratios[k][b][x]) if b in ratios[k] else "—" for k in ("p_u", "every") for x in t]
        e = eff.get(b)
        es = (f"{e['min']:.2g} / {e['median']:.2g} / {e['max']:.2g} | {e['n']} | {e['in_1_10']:.0%}" if e else
              "— | — | —")
        md.append(f"| {b} | " + " | ".join(cells) + f" | {es} |")
    return "\n".join(md)


class WorkPrecision(Section):
    name = "work_precision"
    title = "Error against run time"
    needs = "a steady scene"
    cost = (4.0, 9.0)
    #: repeats: timed runs per setting (median); every: every k-th setting of each list; warmup: "each" (a
    #: warm-up before every setting, excluded) or "backend" (one per backend and scene, then the timed runs)
    sizes = {"quick": {"repeats": 1, "every": 3, "warmup": "backend"},
             "default": {"repeats": 1, "every": 1, "warmup": "backend"}}
    bench_study = "work_precision"

    regime, regime_note = "steady", "its work-precision is in the dynamic --tol table"

    def build(self, ctx):
        from ...benchmarks import all_peer_ratios, effectivity_summary, paper_steady_cases, work_precision
        cases = paper_steady_cases() if ctx.paper else [(ctx.spec.label, "scene", ctx.scene)]
        bench = self.from_bench(ctx)
        size = bench if bench is not None else self.size(ctx)
        warm = size.get("warmup", "each")
        md = [(f"Measured {ctx.bench.caption('work_precision')}: " if bench is not None else "")
              + (f"every setting timed {size['repeats']}× after its own warm-up (median)" if warm == "each" else
                 f"one warm-up solve per backend, then every setting timed {size['repeats']}× (its first call counts: "
                 "caches such as fem's sparsity pattern are built in the timed run)")
              + ", serially in one process"
              + ("" if size["every"] == 1 else f", one setting in {size['every']} of each backend's lists")
              + (". `edema-verify bench` times 3 repeats after a warm-up per setting, and `report --bench DIR` shows "
                 "that run." if bench is None else "."), ""]
        figures, tables, data = [], [], {}
        for label, key, sc in cases:
            if bench is not None:
                wp = bench["cases"][key]
            else:
                ctx.log(f"work-precision: {label}")
                wp = work_precision(sc, ctx.backends, repeats=size["repeats"], every=size["every"], log=ctx.log,
                                    warmup=warm)
            ratios = all_peer_ratios(wp["rows"])
            eff = effectivity_summary(wp["rows"])
            data[key] = {**wp, "peer_ratios": ratios, "effectivity": eff}
            work_precision_plot(wp["rows"], ctx.path(f"wp_{key}.png"), f"error against run time: {label}",
                                timing=(f"median of {size['repeats']} after a warm-up" if warm == "each" else
                                        f"{size['repeats']} run(s) after one warm-up per backend"))
            effectivity_plot(wp["rows"], ctx.path(f"effectivity_{key}.png"), f"effectivity of the estimates: {label}")
            src = f", {ctx.bench.caption('work_precision')}" if bench is not None else ""
            figures += [(f"wp_{key}.png", f"{label}: true error (worst quantity) against median run time; dashed: "
                                          f"the peer, a plain solve_bvp script{src}"),
                        (f"effectivity_{key}.png", f"{label}: estimate ÷ true error, every quantity of every --tol "
                                                   f"row{src}")]
            md += [f"### {label}", "", wp_markdown(wp), "", ratio_markdown(ratios, eff), ""]
            flat = [{k: v for k, v in r.items() if k not in ("true", "estimates", "effectivity")} for r in wp["rows"]]
            tables.append((ctx.csv(f"wp_{key}.csv", flat), f"work-precision rows, {label}"))
        ctx.data["work_precision"] = data
        return Part("\n".join(md), figures=figures, tables=tables, data=data)
