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
    cost = (3.0, 5.0)
    #: n Γ̄ × n Lp̄_damaged (log-spaced) × the damage radii, at tol
    sizes = {"quick": {"n": 9, "R_damage": (0.2, 0.5), "tol": 1e-6},
             "default": {"n": 13, "R_damage": (0.2, 0.5), "tol": 1e-8}}
    bench_study = "map"

    regime = "steady"

    def build(self, ctx):
        from ...damagemap import run_map, square_spec
        from ...scene import named_scene
        mdir = ctx.path("map")
        bench = self.from_bench(ctx)
        units = ctx.units
        if bench is not None:
            _copy_map(os.path.join(ctx.bench.path, "map"), mdir)
            s, grid = bench["summary"], bench["grid"]
            n, nr, tol, backend = len(grid["gamma"]), len(grid["R_damage"]), grid["tol"], grid["backend"]
            src = f" ({ctx.bench.caption('map')})"
        else:
            size = self.size(ctx)
            base = named_scene("fig3") if ctx.paper else ctx.scene
            spec = square_spec(base, size["n"], size["R_damage"], size["tol"], ctx.backends)
            s = run_map(spec, mdir, executor=ctx.executor, workers=os.cpu_count() or 1, progress=False, units=units)
            n, nr, tol, backend = size["n"], len(size["R_damage"]), size["tol"], spec.backend
            src = ""
            if units is not None:
                _si_csv(ctx, mdir, units)

        def rd(f):                                   # map_Rd_<R_damage>.png
            v = float(f[len("map_Rd_"):-len(".png")])
            return f"R_d = {v:g}" if units is None else f"R_d = {units.value('R_damage', v):.3g} mm"
        figures = [(f"map/{f}", f"maximum compressive stress and stretch over the periphery, {rd(f)}{src}")
                   for f in s["figures"]]
        o = s["outcomes"]
        md = (f"{s['points']} points ({n} Γ̄ × {n} Lp̄_damaged × {nr} R_damage), {backend} at tol {tol:g} "
              f"(fd as fallback), every value with its certified error: {o['ok']} solved, {o['no_solution']} with no "
              f"steady state, {o['failed']} failed; {s['wall_time_s']:.1f} s on {s['engine']}, "
              f"{s['throughput_solves_per_s'] or 0:.0f} solves/s, scheduling overhead "
              f"{100 * (s['scheduling_overhead'] or 0):.0f} %{src}. Files: [map.csv](map/map.csv)"
              + (", [map.nc](map/map.nc)" if s["netcdf"] else "")
              + (", [map_si.csv](map_si.csv) (SI columns beside the dimensionless ones)" if units is not None else "")
              + ". The paper leaves the damage thresholds unquantified, so the maps carry none "
              "(`edema-verify map --thresholds stress=S,stretch=E` draws them)."
              + ("" if bench is not None or not ctx.paper else
                 " `edema-verify bench` runs the map at 41 × 41 × 5; `report --bench DIR` shows it here."))
        ctx.data["damage_map"] = s
        tables = [("map/map.csv", "every point of the map")]
        if units is not None and bench is None:
            tables.append(("map_si.csv", "every point of the map, with SI columns"))
        return Part(md, figures=figures, tables=tables, data=s)


def _copy_map(src, dst):
    """A bench map's files (not its resumable chunks) into the report."""
    import shutil
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("chunks"))


def _si_csv(ctx, mdir, units):
    """``map_si.csv``: map.csv with SI columns beside the dimensionless ones."""
    import csv
    with open(os.path.join(mdir, "map.csv"), newline="") as fh:
        rows = [{k: _number(v) for k, v in r.items()} for r in csv.DictReader(fh)]
    ctx.csv("map_si.csv", [units.columns(r) for r in rows])


def _number(v):
    try:
        return float(v)
    except ValueError:
        return v


class Existence(Section):
    name = "existence"
    title = "Existence: where the finite-strain branch turns"
    needs = "a finite-strain steady scene (the paper report: soft tissue, λ̄ = 0, μ̄ = 0.125, Γ̄ = ∞)"
    cost = (5.0, 6.0)
    #: points per piece of the spectral branches compared (the last shows whether the turn moves with N)
    sizes = {"quick": {"N": (32, 64)}, "default": {"N": (32, 64)}}

    regime = "steady"

    def why_not(self, sc):
        return "small strain is linear in Ȳ (no fold)" if sc.kinematics != "finite" else None

    def build(self, ctx):
        from ...scene import named_scene
        from ..figures import _plt, _save
        from ..tasks import fold_task
        if ctx.paper:
            cases = [("soft fig3: λ̄ = 0, μ̄ = 0.125, Γ̄ = ∞", named_scene("fig3", lam=0.0, mu=0.125, gamma="inf", Y=1.5)),
                     ("soft, uniform Lp̄ = 10", named_scene("fig3", Lp=10.0, lam=0.0, mu=0.125, gamma="inf", Y=3.0)),
                     ("fig3 (λ̄ = 0.5, μ̄ = 0.25, Γ̄ = 1)", named_scene("fig3", Y=3.0))]
        else:
            cases = [(ctx.spec.label, ctx.scene.replace(Y=max(ctx.scene.Y * 3.0, ctx.scene.Y + 1.0)))]
        Ns = self.size(ctx)["N"]
        units = ctx.units
        Yv = (lambda y: y) if units is None else (lambda y: units.value("Y", y))
        Yf = (lambda y: f"Ȳ = {y:.4f}") if units is None else (lambda y: f"Y = {Yv(y):.5g} Pa")
        rows = []
        plt = _plt()
        fig, ax = plt.subplots(figsize=(7, 4.8))
        f = ((lambda v: "none" if v is None else f"{v:.5f}") if units is None else
             (lambda v: "none" if v is None else f"{Yv(v):.6g} Pa"))
        ctx.log(f"fold search: {len(cases)} cases × N = {', '.join(map(str, Ns))} on the pool")
        jobs = [(sc, N) for _, sc in cases for N in Ns]
        found = ctx.map(fold_task, [sc for sc, _ in jobs], [N for _, N in jobs])
        for i, (label, sc) in enumerate(cases):
            br = dict(zip(Ns, found[i * len(Ns):(i + 1) * len(Ns)]))
            top = br[Ns[-1]]
            ax.plot(top.strain0, Yv(np.asarray(top.Y)), "o-", ms=3,
                    label=f"{label}: " + (f"turns at {Yf(top.fold)}" if top.fold else f"no turn to {Yf(sc.Y)}"))
            row = {"case": label, "searched_to": sc.Y}
            for N, b in br.items():
                row[f"fold_N{N}"] = b.fold
                row[f"strain_N{N}"] = b.strain0[int(np.argmax(b.Y))] if b.fold else None
            rows.append(row)
        ax.set_xlabel("f′(0) − 1 (radial strain at the centre)")
        ax.set_ylabel(r"$\bar Y$" if units is None else units.label("Y", "Y"))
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
        md += ["| case | " + " | ".join(f"N = {N}" for N in Ns) + " | searched up to "
               + ("Ȳ" if units is None else "Y [Pa]") + " |", "|---|" + "---|" * len(Ns) + "---|"]
        md += ["| " + r["case"] + " | " + " | ".join(
            "none" if r[f"fold_N{N}"] is None else f"{f(r[f'fold_N{N}'])} ({r[f'strain_N{N}']:.3g})" for N in Ns)
               + f" | {Yv(r['searched_to']):g} |" for r in rows]
        ctx.data["existence"] = rows
        what = "Ȳ" if units is None else "Y [Pa]"
        out = rows if units is None else [units.columns(r, like={k: "Y" for k in r if k.startswith("fold_")}
                                                         | {"searched_to": "Y"}) for r in rows]
        return Part("\n".join(md), figures=[("fold.png", f"{what} along the finite-strain branch against the "
                                                         "centre's radial strain: a fold is where the branch turns back")],
                    tables=[(ctx.csv("fold.csv", out), "fold locations")])
