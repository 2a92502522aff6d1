"""The damage map (stress against strain damage over Γ̄ × Lp̄_damaged × R_damage) and the
existence of the finite-strain steady state (the fold, by pseudo-arclength continuation)."""
from __future__ import annotations

import os

import numpy as np

from ..core import Part, Section


class DamageMap(Section):
    name = "damage_map"
    title = "Damage map: stress or strain damage"
    needs = "a steady scene (the paper report: fig3's tissue over Γ̄ × Lp̄_damaged × R_damage)"
    cost = (5.0, 56.0)

    regime = "steady"

    def build(self, ctx):
        from ...damagemap import MapSpec, run_map
        from ...scene import named_scene
        base = named_scene("fig3") if ctx.paper else ctx.scene
        n, nr = (9, (0.2, 0.5)) if ctx.quick else (41, (0.1, 0.2, 0.3, 0.5, 0.7))
        tol = 1e-6 if ctx.quick else 1e-8
        spec = MapSpec(base, list(np.logspace(-2, 2, n)), list(np.logspace(-1, 3, n)), list(nr),
                       backend="spectral" if "spectral" in ctx.backends else ctx.backends[0], tol=tol)
        mdir = ctx.path("map")
        s = run_map(spec, mdir, executor=ctx.executor, workers=os.cpu_count() or 1, progress=False)
        figures = [(f"map/{f}", f"maximum compressive stress and stretch over the periphery, {f[7:-4].replace('_', ' = ')}")
                   for f in s["figures"]]
        o = s["outcomes"]
        md = (f"{s['points']} points ({n} Γ̄ × {n} Lp̄_damaged × {len(nr)} R_damage), {spec.backend} at tol {tol:g} "
              f"(fd as fallback), every value with its certified error: {o['ok']} solved, {o['no_solution']} with no "
              f"steady state, {o['failed']} failed; {s['wall_time_s']:.1f} s on {s['engine']}, "
              f"{s['throughput_solves_per_s'] or 0:.0f} solves/s, scheduling overhead "
              f"{100 * (s['scheduling_overhead'] or 0):.0f} %. Files: [map.csv](map/map.csv)"
              + (", [map.nc](map/map.nc)" if s["netcdf"] else "") + ". The paper leaves the damage thresholds "
              "unquantified, so the maps carry none (`edema-verify map --thresholds stress=S,stretch=E` draws them).")
        ctx.data["damage_map"] = s
        return Part(md, figures=figures, tables=[("map/map.csv", "every point of the map")], data=s)


class Existence(Section):
    name = "existence"
    title = "Existence: the fold of the finite-strain branch"
    needs = "a finite-strain steady scene (the paper report: soft tissue, λ̄ = 0, μ̄ = 0.125, Γ̄ = ∞)"
    cost = (1.5, 1.5)

    regime = "steady"

    def why_not(self, sc):
        return "small strain is linear in Ȳ (no fold)" if sc.kinematics != "finite" else None

    def build(self, ctx):
        from ...fold import locate_fold
        from ...scene import named_scene
        from ..figures import _plt, _save
        if ctx.paper:
            cases = [("soft fig3: λ̄ = 0, μ̄ = 0.125, Γ̄ = ∞", named_scene("fig3", lam=0.0, mu=0.125, gamma="inf", Y=1.5)),
                     ("soft, uniform Lp̄ = 10", named_scene("fig3", Lp=10.0, lam=0.0, mu=0.125, gamma="inf", Y=3.0)),
                     ("fig3 (λ̄ = 0.5, μ̄ = 0.25, Γ̄ = 1)", named_scene("fig3", Y=3.0))]
        else:
            cases = [(ctx.spec.label, ctx.scene.replace(Y=max(ctx.scene.Y * 3.0, ctx.scene.Y + 1.0)))]
        rows = []
        plt = _plt()
        fig, ax = plt.subplots(figsize=(7, 4.8))
        for label, sc in cases:
            ctx.log(f"fold search: {label}")
            b32 = locate_fold(sc, N=32, ds0=0.01)
            b48 = locate_fold(sc, N=48, ds0=0.01)
            ax.plot(b32.strain0, b32.Y, "o-", ms=3, label=f"{label}: " + (f"fold Ȳ* = {b32.fold:.4f}" if b32.fold
                                                                          else f"no fold to Ȳ = {sc.Y:g}"))
            rows.append({"case": label, "fold_N32": b32.fold, "fold_N48": b48.fold, "searched_to": sc.Y,
                         "points": len(b32.Y)})
        ax.set_xlabel("f′(0) − 1 (radial strain at the centre)")
        ax.set_ylabel(r"$\bar Y$")
        ax.set_xscale("symlog", linthresh=0.1)
        ax.set_title("pseudo-arclength continuation of the finite-strain branch in Ȳ")
        ax.legend(fontsize=7)
        _save(fig, ctx.path("fold.png"))
        f = lambda v: "none" if v is None else f"{v:.5f}"
        md = ["Beyond a fold Ȳ* the finite-strain steady state does not exist near its branch: every solver must fail "
              "there, a finding about the model (map outcome `no_solution` with the fold), not a solver failure. "
              "Spectral discretisation, N = 32 and 48 points per piece; Ȳ* is the vertex of a parabola through the three "
              "branch points around the turn, so the two values' difference is the location's uncertainty "
              "(discretisation and step placement together).", "",
              "| case | Ȳ* (N = 32) | Ȳ* (N = 48) | searched up to Ȳ | branch points |", "|---|---|---|---|---|"]
        md += [f"| {r['case']} | {f(r['fold_N32'])} | {f(r['fold_N48'])} | {r['searched_to']:g} | {r['points']} |"
               for r in rows]
        ctx.data["existence"] = rows
        return Part("\n".join(md), figures=[("fold.png", "Ȳ along the finite-strain branch against the centre's "
                                                         "radial strain: a fold is where the branch turns back")],
                    tables=[(ctx.csv("fold.csv", rows), "fold locations")])
