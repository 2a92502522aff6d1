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
    title = "Existence: where the finite-strain branch turns"
    needs = "a finite-strain steady scene (the paper report: soft tissue, λ̄ = 0, μ̄ = 0.125, Γ̄ = ∞)"
    cost = (4.0, 8.0)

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
        Ns = (32, 64) if ctx.quick else (32, 48, 64)         # N = 64 shows whether the turn moves with N
        rows = []
        plt = _plt()
        fig, ax = plt.subplots(figsize=(7, 4.8))
        f = lambda v: "none" if v is None else f"{v:.5f}"
        for label, sc in cases:
            ctx.log(f"fold search: {label}")
            br = {N: locate_fold(sc, N=N, ds0=0.01) for N in Ns}
            top = br[Ns[-1]]
            ax.plot(top.strain0, top.Y, "o-", ms=3, label=f"{label}: " + (f"turns at Ȳ = {top.fold:.4f}" if top.fold
                                                                         else f"no turn to Ȳ = {sc.Y:g}"))
            row = {"case": label, "searched_to": sc.Y}
            for N, b in br.items():
                row[f"fold_N{N}"] = b.fold
                row[f"strain_N{N}"] = b.strain0[int(np.argmax(b.Y))] if b.fold else None
            rows.append(row)
        ax.set_xlabel("f′(0) − 1 (radial strain at the centre)")
        ax.set_ylabel(r"$\bar Y$")
        ax.set_xscale("symlog", linthresh=0.1)
        ax.set_title(f"pseudo-arclength continuation of the finite-strain branch in Ȳ (N = {Ns[-1]})")
        ax.legend(fontsize=7)
        _save(fig, ctx.path("fold.png"))
        moved = [r["case"] for r in rows if r[f"fold_N{Ns[-1]}"] is not None and r[f"fold_N{Ns[0]}"] is not None
                 and abs(r[f"fold_N{Ns[-1]}"] - r[f"fold_N{Ns[0]}"]) > 1e-4]
        md = ["Beyond the largest Ȳ of the finite-strain branch there is no steady state near it: every solver must "
              "fail there, a finding about the model (map outcome `no_solution` with that Ȳ), not a solver failure. "
              f"Spectral discretisation, N = {', '.join(map(str, Ns))} points per piece; the turn is refined by "
              "restarting with 1/8 of the step three times, Ȳ at the turn being the vertex of a parabola in arclength. "
              "Each cell: Ȳ at the turn (the centre's radial strain f′(0) − 1 there).", ""]
        if moved:
            md += ["**Not converged in N** for " + "; ".join(moved) + ": with more points the branch goes on to larger "
                   "strain before it turns, and Ȳ at the turn rises. A turn at low N is then a resolution artefact; "
                   "the branch itself saturates (Ȳ grows by parts in 1e4 while the centre strain grows tenfold), so the "
                   "steady state is lost near the largest Ȳ listed, at strains no tissue survives.", ""]
        md += ["| case | " + " | ".join(f"N = {N}" for N in Ns) + " | searched up to Ȳ |",
               "|---|" + "---|" * len(Ns) + "---|"]
        md += ["| " + r["case"] + " | " + " | ".join(
            "none" if r[f"fold_N{N}"] is None else f"{f(r[f'fold_N{N}'])} ({r[f'strain_N{N}']:.3g})" for N in Ns)
               + f" | {r['searched_to']:g} |" for r in rows]
        ctx.data["existence"] = rows
        return Part("\n".join(md), figures=[("fold.png", "Ȳ along the finite-strain branch against the centre's "
                                                         "radial strain: a fold is where the branch turns back")],
                    tables=[(ctx.csv("fold.csv", rows), "fold locations")])
